#include "grainmesh/util/progress.hpp"

namespace grainmesh {
namespace {
class NullProgress final : public ProgressSink {
 public:
  void begin(std::string_view, int64_t) override {}
  void update(int64_t) override {}
  void end() override {}
};
}  // namespace

ProgressSink& nullProgress() {
  static NullProgress sink;
  return sink;
}

}  // namespace grainmesh

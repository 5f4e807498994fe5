#pragma once
// Items handed between the filters of a tbb::parallel_pipeline as raw
// pointers, owned here rather than by the pipeline: when a filter throws,
// oneTBB cancels the pipeline and drops the items then in flight without
// destroying them (LeakSanitizer showed shared_ptr items of the extraction
// leaking after an input error). Whatever is still here when the owner goes
// out of scope is freed with it.
#include <algorithm>
#include <memory>
#include <mutex>
#include <vector>

namespace grainmesh {

template <class Item>
class PipelineItems {
 public:
  // A new item, owned here until release().
  Item* make() {
    auto item = std::make_unique<Item>();
    Item* raw = item.get();
    std::lock_guard lock(mutex_);
    items_.push_back(std::move(item));
    return raw;
  }
  // Frees an item the last filter is done with (at most the pipeline's
  // tokens are held, so the search is short).
  void release(Item* item) {
    std::unique_ptr<Item> freed;
    std::lock_guard lock(mutex_);
    const auto it = std::find_if(items_.begin(), items_.end(), [&](const auto& owned) { return owned.get() == item; });
    if (it == items_.end()) return;
    freed = std::move(*it);
    *it = std::move(items_.back());
    items_.pop_back();
  }

 private:
  std::mutex mutex_;
  std::vector<std::unique_ptr<Item>> items_;
};

}  // namespace grainmesh

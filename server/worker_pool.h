// WorkerPool: a fixed set of application threads that run the work gRPC
// reactors must not do on the library's threads (image decoding,
// descriptors, place memory updates, RocksDB writes).
//
// Tasks run in FIFO order of submission across the pool; ordering within a
// stream is the caller's business (each stream keeps at most one task
// queued). Thread-safe. The destructor runs every task already submitted,
// then joins.
#ifndef TOPOS_SERVER_WORKER_POOL_H_
#define TOPOS_SERVER_WORKER_POOL_H_

#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"

namespace topos::server {

class WorkerPool {
 public:
  // `threads` >= 1.
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Queues `task`. Tasks submitted after the destructor started are run
  // inline by the caller (so a draining stream still completes).
  void Submit(std::function<void()> task);

  // Tasks waiting for a thread.
  size_t queued() const;

 private:
  void Run();

  mutable absl::Mutex mutex_;
  absl::CondVar wake_;
  std::deque<std::function<void()>> tasks_ ABSL_GUARDED_BY(mutex_);
  bool stopping_ ABSL_GUARDED_BY(mutex_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_WORKER_POOL_H_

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

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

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

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> tasks_;  // guarded by mutex_
  bool stopping_ = false;                    // guarded by mutex_
  std::vector<std::thread> threads_;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_WORKER_POOL_H_

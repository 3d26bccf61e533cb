// BlackholeProxy: a loopback TCP proxy for tests that can stop forwarding
// without closing anything, the way a Wi-Fi partition looks to a server: the
// connection stays ESTABLISHED, bytes just stop arriving and nothing is
// acknowledged above TCP.
//
// Thread-safe: Partition() may be called from any thread; the proxy owns its
// threads and joins them in the destructor.
#ifndef TOPOS_TESTS_SUPPORT_BLACKHOLE_PROXY_H_
#define TOPOS_TESTS_SUPPORT_BLACKHOLE_PROXY_H_

#include <atomic>
#include <memory>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"

namespace topos::testing {

class BlackholeProxy {
 public:
  // Listens on 127.0.0.1 (an OS-chosen port) and forwards every accepted
  // connection to 127.0.0.1:`upstream_port`.
  static absl::StatusOr<std::unique_ptr<BlackholeProxy>> Start(int upstream_port);
  ~BlackholeProxy();
  BlackholeProxy(const BlackholeProxy&) = delete;
  BlackholeProxy& operator=(const BlackholeProxy&) = delete;

  int port() const { return port_; }
  // From now on nothing is forwarded in either direction, and the sockets
  // stay open until the proxy is destroyed.
  void Partition() { partitioned_ = true; }

 private:
  BlackholeProxy(int listen_fd, int port, int upstream_port)
      : listen_fd_(listen_fd), port_(port), upstream_port_(upstream_port) {}
  void AcceptLoop();
  void Forward(int client_fd, int upstream_fd);

  const int listen_fd_;
  const int port_;
  const int upstream_port_;
  std::atomic<bool> partitioned_{false};
  std::atomic<bool> stopping_{false};
  std::thread acceptor_;
  absl::Mutex mutex_;
  std::vector<std::thread> forwarders_ ABSL_GUARDED_BY(mutex_);
  std::vector<int> fds_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_BLACKHOLE_PROXY_H_

# topos-server's settings (key=value ServerConfig fields, as in
# deploy/server.conf), mounted at /etc/topos.
apiVersion: v1
kind: ConfigMap
metadata:
  name: topos-config
  labels:
    app.kubernetes.io/name: topos
data:
  server.conf: |
    listen = 0.0.0.0:50051
    metrics_listen = 0.0.0.0:9464
    data_dir = /var/lib/topos
    # Plaintext, open access: the cluster network is trusted here. To
    # secure it, mount a TLS Secret and a credentials file and replace this
    # with tls_cert, tls_key and credentials_file (README, "Secured
    # deployment").
    allow_insecure = true
    # Less than the pod's terminationGracePeriodSeconds (30): the drain,
    # then RocksDB's close, must end before the kubelet's SIGKILL.
    drain_grace_ms = 10000
    worker_threads = 2

# Prometheus scrape config for one calwatch cell PC (Debian's prometheus 2.42 or newer).
# The daemon serves /metrics on its HTTP API, bound to 127.0.0.1 by default: set the target to
# the address and port of `[daemon]` in the calwatch config (9468 is the example config's).
global:
  scrape_interval: 30s
  evaluation_interval: 30s

rule_files:
  - alerts.yml

scrape_configs:
  - job_name: calwatch
    metrics_path: /metrics
    scrape_interval: 30s
    scrape_timeout: 10s
    static_configs:
      - targets: ["127.0.0.1:9468"]
        labels:
          cell: cell-1

# alerting:
#   alertmanagers:
#     - static_configs:
#         - targets: ["127.0.0.1:9093"]

# Grafana dashboard provider for calwatch. Install (see docs/deployment.md):
#   install -D -m 0644 deploy/grafana/provisioning.yml /etc/grafana/provisioning/dashboards/calwatch.yml
#   install -D -m 0644 deploy/grafana/calwatch-dashboard.json /var/lib/grafana/dashboards/calwatch/calwatch-dashboard.json
# The dashboard's uid is `calwatch-cell`; it asks for a Prometheus datasource ($datasource) and
# the cameras ($camera) from label_values(calwatch_check_verdict, camera).
apiVersion: 1
providers:
  - name: calwatch
    orgId: 1
    folder: calwatch
    folderUid: calwatch
    type: file
    disableDeletion: true
    allowUiUpdates: false
    updateIntervalSeconds: 60
    options:
      path: /var/lib/grafana/dashboards/calwatch
      foldersFromFilesStructure: false

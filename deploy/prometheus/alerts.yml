# calwatch alert rules. Every alert has a severity, a summary, a description and a runbook
# anchor into docs/runbooks.md; `promtool test rules alerts_test.yml` proves each
# fires when it should and stays quiet when it should not.
#
# Value alerts (drift, failing, overdue, uncommissioned, stale) go silent when the daemon dies
# (its series go stale), so CalwatchDaemonDown and CalwatchDaemonAbsent cover that case.
# Counter alerts fire on a series' first increment too (see CalwatchPickLogDroppingFrames).
# No group-level `labels:` (Prometheus 2.42 rejects them).
groups:
  - name: calwatch
    rules:
      - alert: CalwatchDriftAlarm
        expr: calwatch_check_verdict{verdict="alarm"} == 1
        labels:
          severity: critical
        annotations:
          summary: "Camera {{ $labels.camera }}: fiducial drift alarm"
          description: >-
            The last fiducial check of camera {{ $labels.camera }} on {{ $labels.instance }} found a
            significant drift above the alarm threshold:
            {{ with printf `1000 * calwatch_drift_translation_meters{camera="%s",instance="%s"}` $labels.camera $labels.instance | query }}{{ . | first | value | printf "%.3f" }}{{ end }} mm,
            {{ with printf `57.29577951308232 * calwatch_drift_rotation_radians{camera="%s",instance="%s"}` $labels.camera $labels.instance | query }}{{ . | first | value | printf "%.4f" }}{{ end }} deg.
            Picks through this camera are suspect until it is checked.
          runbook: "docs/runbooks.md#calwatchdriftalarm"

      - alert: CalwatchDriftWarn
        expr: calwatch_check_verdict{verdict="warn"} == 1
        labels:
          severity: warning
        annotations:
          summary: "Camera {{ $labels.camera }}: fiducial drift above the warn threshold"
          description: >-
            The last fiducial check of camera {{ $labels.camera }} on {{ $labels.instance }} found a
            significant drift above the warn threshold:
            {{ with printf `1000 * calwatch_drift_translation_meters{camera="%s",instance="%s"}` $labels.camera $labels.instance | query }}{{ . | first | value | printf "%.3f" }}{{ end }} mm,
            {{ with printf `57.29577951308232 * calwatch_drift_rotation_radians{camera="%s",instance="%s"}` $labels.camera $labels.instance | query }}{{ . | first | value | printf "%.4f" }}{{ end }} deg.
          runbook: "docs/runbooks.md#calwatchdriftwarn"

      - alert: CalwatchCheckFailing
        expr: calwatch_check_verdict{verdict="failed"} == 1
        labels:
          severity: warning
        annotations:
          summary: "Camera {{ $labels.camera }}: fiducial check failed"
          description: >-
            The last fiducial check of camera {{ $labels.camera }} on {{ $labels.instance }} could not
            measure the fiducial (camera unavailable, fiducial not found, frame size or reprojection);
            `calwatch monitor history --camera {{ $labels.camera }}` shows the reason.
            Drift is not being watched meanwhile.
          runbook: "docs/runbooks.md#calwatchcheckfailing"

      - alert: CalwatchCheckOverdue
        expr: >-
          time() - calwatch_last_successful_check_timestamp_seconds
          > calwatch_check_interval_seconds
        for: 15m
        labels:
          severity: warning
        annotations:
          summary: "Camera {{ $labels.camera }}: no successful fiducial check for over a shift"
          description: >-
            The last fiducial check of camera {{ $labels.camera }} on {{ $labels.instance }} that
            measured the fiducial was {{ $value | humanizeDuration }} ago, longer than one shift
            interval. The scheduler may be stuck or every check since has failed.
          runbook: "docs/runbooks.md#calwatchcheckoverdue"

      - alert: CalwatchUncommissioned
        expr: calwatch_check_verdict{verdict="uncommissioned"} == 1
        labels:
          severity: warning
        annotations:
          summary: "Camera {{ $labels.camera }}: fiducial not commissioned for the active calibration"
          description: >-
            Camera {{ $labels.camera }} on {{ $labels.instance }} has no fiducial reference measured
            through its active intrinsics and hand-eye (new install or recalibration), so drift is
            not being watched. Run `calwatch monitor commission --camera {{ $labels.camera }}`.
          runbook: "docs/runbooks.md#calwatchuncommissioned"

      - alert: CalwatchCalibrationStale
        expr: calwatch_calibration_info{stale="true"} == 1
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "Camera {{ $labels.camera }}: {{ $labels.kind }} calibration is stale"
          description: >-
            The active {{ $labels.kind }} version {{ $labels.version }} of camera {{ $labels.camera }}
            (lens {{ $labels.lens }}) was solved under other intrinsics than the active ones.
          runbook: "docs/runbooks.md#calwatchcalibrationstale"

      # A counter series that appears with its first increment (a camera or reason the daemon
      # did not export at 0 at start-up) has no earlier sample, so increase() over it is empty
      # and a one-off burst would never fire: a series absent 10 minutes ago counts with its
      # whole value (a counter starts at 0), every other one with increase().
      - alert: CalwatchPickLogDroppingFrames
        expr: >-
          sum by (job, instance) (
            (calwatch_pick_frames_dropped_total unless calwatch_pick_frames_dropped_total offset 10m)
            or increase(calwatch_pick_frames_dropped_total[10m])
          ) > 0
        labels:
          severity: warning
        annotations:
          summary: "Pick log on {{ $labels.instance }} is dropping frames"
          description: >-
            The pick log on {{ $labels.instance }} dropped {{ $value | printf "%.0f" }} frames in the
            last 10 minutes (queue full, or a frame not encoded within max_frame_wait_s); pick
            records are kept, their images are not.
          runbook: "docs/runbooks.md#calwatchpicklogdroppingframes"

      # A lost pick is worse than a lost frame (its record, poses and keypoints are gone), so
      # any dropped pick or pick-log write error fires at once, critical; same first-increment
      # form as CalwatchPickLogDroppingFrames.
      - alert: CalwatchPickLogLosingPicks
        expr: >-
          sum by (job, instance) (
            (calwatch_picks_dropped_total unless calwatch_picks_dropped_total offset 10m)
            or increase(calwatch_picks_dropped_total[10m])
          ) > 0
          or
          sum by (job, instance) (
            (calwatch_pick_log_write_errors_total unless calwatch_pick_log_write_errors_total offset 10m)
            or increase(calwatch_pick_log_write_errors_total[10m])
          ) > 0
        labels:
          severity: critical
        annotations:
          summary: "Pick log on {{ $labels.instance }} is losing picks"
          description: >-
            The pick log on {{ $labels.instance }} dropped whole picks (queue full or write error:
            calwatch_picks_dropped_total{reason}) or failed to write its files
            (calwatch_pick_log_write_errors_total) in the last 10 minutes; those picks have no
            record at all.
          runbook: "docs/runbooks.md#calwatchpickloglosingpicks"

      # Retention by size keeps the log near its budget by design; that is news only when the
      # budget cannot hold retention_max_age_s at the current rate (picks younger than that age
      # are about to be deleted by size) or the log is over its budget (retention cannot keep
      # up: a file it cannot delete, another process filling the disk under the floor).
      - alert: CalwatchPickLogNearBudget
        expr: >-
          (
            calwatch_pick_log_used_bytes > 0.9 * calwatch_pick_log_budget_bytes
            and calwatch_pick_log_budget_short == 1
          )
          or calwatch_pick_log_used_bytes > 1.05 * calwatch_pick_log_budget_bytes
        for: 15m
        labels:
          severity: warning
        annotations:
          summary: "Pick log on {{ $labels.instance }} is within 10 % of its size budget"
          description: >-
            The pick log on {{ $labels.instance }} holds {{ $value | humanize1024 }}B, within 10 %
            of its size budget (calwatch_pick_log_budget_bytes) while the budget holds less than
            the retention age at the current rate (calwatch_pick_log_budget_short), or over it:
            retention by size is deleting picks younger than retention_max_age_s.
          runbook: "docs/runbooks.md#calwatchpicklognearbudget"

      - alert: CalwatchDaemonDown
        expr: up{job="calwatch"} == 0
        for: 2m
        labels:
          severity: critical
        annotations:
          summary: "calwatch daemon on {{ $labels.instance }} is down"
          description: >-
            Prometheus cannot scrape the calwatch daemon on {{ $labels.instance }}: no fiducial
            checks, no pick log, and every other calwatch alert is silent until it is back.
          runbook: "docs/runbooks.md#calwatchdaemondown"

      - alert: CalwatchDaemonAbsent
        expr: absent(up{job="calwatch"})
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "No calwatch daemon is being scraped"
          description: >-
            Prometheus has no `up` series for job calwatch at all (scrape config or service
            discovery lost the target), so nothing about the cell's calibration is being watched.
          runbook: "docs/runbooks.md#calwatchdaemonabsent"

# promtool test rules alerts_test.yml
# Each alert is shown firing when it should and quiet when it should not. Sample intervals stay
# under 5 minutes (longer gaps make series stale between samples and alerts never fire);
# time() starts at 0.
rule_files:
  - alerts.yml

evaluation_interval: 1m

tests:
  # Drift: ok for 10 min, warn for 10, alarm for 10, ok again.
  - interval: 1m
    input_series:
      - series: 'calwatch_check_verdict{job="calwatch",instance="cell1:9468",camera="24051234",verdict="ok"}'
        values: '1+0x9 0+0x19 1+0x10'
      - series: 'calwatch_check_verdict{job="calwatch",instance="cell1:9468",camera="24051234",verdict="warn"}'
        values: '0+0x9 1+0x9 0+0x20'
      - series: 'calwatch_check_verdict{job="calwatch",instance="cell1:9468",camera="24051234",verdict="alarm"}'
        values: '0+0x19 1+0x9 0+0x10'
      - series: 'calwatch_drift_translation_meters{job="calwatch",instance="cell1:9468",camera="24051234"}'
        values: '0.0001+0x9 0.0004+0x9 0.0015+0x9 0.0001+0x10'
      - series: 'calwatch_drift_rotation_radians{job="calwatch",instance="cell1:9468",camera="24051234"}'
        values: '0.0001+0x40'
      - series: 'up{job="calwatch",instance="cell1:9468"}'
        values: '1+0x40'
    alert_rule_test:
      - eval_time: 5m
        alertname: CalwatchDriftWarn
        exp_alerts: []
      - eval_time: 5m
        alertname: CalwatchDriftAlarm
        exp_alerts: []
      - eval_time: 15m
        alertname: CalwatchDriftWarn
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468", camera: "24051234", verdict: warn}
            exp_annotations:
              summary: "Camera 24051234: fiducial drift above the warn threshold"
              description: "The last fiducial check of camera 24051234 on cell1:9468 found a significant drift above the warn threshold: 0.400 mm, 0.0057 deg."
              runbook: "docs/runbooks.md#calwatchdriftwarn"
      - eval_time: 15m
        alertname: CalwatchDriftAlarm
        exp_alerts: []
      - eval_time: 25m
        alertname: CalwatchDriftAlarm
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch, instance: "cell1:9468", camera: "24051234", verdict: alarm}
            exp_annotations:
              summary: "Camera 24051234: fiducial drift alarm"
              description: "The last fiducial check of camera 24051234 on cell1:9468 found a significant drift above the alarm threshold: 1.500 mm, 0.0057 deg. Picks through this camera are suspect until it is checked."
              runbook: "docs/runbooks.md#calwatchdriftalarm"
      - eval_time: 25m
        alertname: CalwatchDriftWarn
        exp_alerts: []
      - eval_time: 35m
        alertname: CalwatchDriftAlarm
        exp_alerts: []
      - eval_time: 35m
        alertname: CalwatchDriftWarn
        exp_alerts: []
      - eval_time: 35m
        alertname: CalwatchDaemonDown
        exp_alerts: []
      - eval_time: 35m
        alertname: CalwatchDaemonAbsent
        exp_alerts: []

  # Failing from 10 min; a recalibration makes the camera uncommissioned from 20 to 30 min.
  - interval: 1m
    input_series:
      - series: 'calwatch_check_verdict{job="calwatch",instance="cell1:9468",camera="24051234",verdict="failed"}'
        values: '0+0x9 1+0x9 0+0x20'
      - series: 'calwatch_check_verdict{job="calwatch",instance="cell1:9468",camera="24051234",verdict="uncommissioned"}'
        values: '0+0x19 1+0x9 0+0x10'
    alert_rule_test:
      - eval_time: 5m
        alertname: CalwatchCheckFailing
        exp_alerts: []
      - eval_time: 5m
        alertname: CalwatchUncommissioned
        exp_alerts: []
      - eval_time: 12m
        alertname: CalwatchCheckFailing
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468", camera: "24051234", verdict: failed}
            exp_annotations:
              summary: "Camera 24051234: fiducial check failed"
              description: "The last fiducial check of camera 24051234 on cell1:9468 could not measure the fiducial (camera unavailable, fiducial not found, frame size or reprojection); `calwatch monitor history --camera 24051234` shows the reason. Drift is not being watched meanwhile."
              runbook: "docs/runbooks.md#calwatchcheckfailing"
      - eval_time: 25m
        alertname: CalwatchCheckFailing
        exp_alerts: []
      - eval_time: 25m
        alertname: CalwatchUncommissioned
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468", camera: "24051234", verdict: uncommissioned}
            exp_annotations:
              summary: "Camera 24051234: fiducial not commissioned for the active calibration"
              description: "Camera 24051234 on cell1:9468 has no fiducial reference measured through its active intrinsics and hand-eye (new install or recalibration), so drift is not being watched. Run `calwatch monitor commission --camera 24051234`."
              runbook: "docs/runbooks.md#calwatchuncommissioned"
      - eval_time: 35m
        alertname: CalwatchUncommissioned
        exp_alerts: []

  # Overdue: one-hour shifts. Camera A's last success is at t=0 and never again; camera B is
  # checked again at 50 min. A fires once 1 h has passed plus the 15 min `for`; B stays quiet.
  - interval: 1m
    input_series:
      - series: 'calwatch_last_successful_check_timestamp_seconds{job="calwatch",instance="cell1:9468",camera="A"}'
        values: '0+0x120'
      - series: 'calwatch_check_interval_seconds{job="calwatch",instance="cell1:9468",camera="A"}'
        values: '3600+0x120'
      - series: 'calwatch_last_successful_check_timestamp_seconds{job="calwatch",instance="cell1:9468",camera="B"}'
        values: '0+0x49 3000+0x70'
      - series: 'calwatch_check_interval_seconds{job="calwatch",instance="cell1:9468",camera="B"}'
        values: '3600+0x120'
    alert_rule_test:
      - eval_time: 59m
        alertname: CalwatchCheckOverdue
        exp_alerts: []
      - eval_time: 70m
        alertname: CalwatchCheckOverdue
        exp_alerts: []
      - eval_time: 80m
        alertname: CalwatchCheckOverdue
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468", camera: A}
            exp_annotations:
              summary: "Camera A: no successful fiducial check for over a shift"
              description: "The last fiducial check of camera A on cell1:9468 that measured the fiducial was 1h 20m 0s ago, longer than one shift interval. The scheduler may be stuck or every check since has failed."
              runbook: "docs/runbooks.md#calwatchcheckoverdue"

  # Stale calibration: the hand-eye turns stale at 20 min (a new intrinsics version was activated).
  - interval: 1m
    input_series:
      - series: 'calwatch_calibration_info{job="calwatch",instance="cell1:9468",kind="hand-eye",camera="24051234",lens="lm8hc",version="4",stale="false"}'
        values: '1+0x19'
      - series: 'calwatch_calibration_info{job="calwatch",instance="cell1:9468",kind="hand-eye",camera="24051234",lens="lm8hc",version="4",stale="true"}'
        values: '_x20 1+0x20'
    alert_rule_test:
      - eval_time: 15m
        alertname: CalwatchCalibrationStale
        exp_alerts: []
      - eval_time: 22m
        alertname: CalwatchCalibrationStale
        exp_alerts: []
      - eval_time: 30m
        alertname: CalwatchCalibrationStale
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468", kind: hand-eye, camera: "24051234", lens: lm8hc, version: "4", stale: "true"}
            exp_annotations:
              summary: "Camera 24051234: hand-eye calibration is stale"
              description: "The active hand-eye version 4 of camera 24051234 (lens lm8hc) was solved under other intrinsics than the active ones."
              runbook: "docs/runbooks.md#calwatchcalibrationstale"

  # Pick log: 5 frames dropped per minute from 20 to 30 min, none before or after.
  - interval: 1m
    input_series:
      - series: 'calwatch_pick_frames_dropped_total{job="calwatch",instance="cell1:9468"}'
        values: '0+0x20 5+5x9 50+0x30'
    alert_rule_test:
      - eval_time: 15m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts: []
      - eval_time: 30m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is dropping frames"
              description: "The pick log on cell1:9468 dropped 50 frames in the last 10 minutes (queue full, or a frame not encoded within max_frame_wait_s); pick records are kept, their images are not."
              runbook: "docs/runbooks.md#calwatchpicklogdroppingframes"
      - eval_time: 55m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts: []

  # Pick log, counters that appear with their first increment (the real exporter: no 0 sample
  # before). Camera A: a one-off burst of 3 frames at 20 min, never again. Camera B exports
  # `overload` at 0 from the start (5 at 40 min) and `late` only from its first drop, a single
  # frame at 45 min. Each fires for the 10 minutes after its first increment, then goes quiet.
  - interval: 1m
    input_series:
      - series: 'calwatch_pick_frames_dropped_total{job="calwatch",instance="cell1:9468",camera="A",reason="late"}'
        values: '_x20 3+0x60'
      - series: 'calwatch_pick_frames_dropped_total{job="calwatch",instance="cell2:9468",camera="B",reason="overload"}'
        values: '0+0x39 5+0x40'
      - series: 'calwatch_pick_frames_dropped_total{job="calwatch",instance="cell2:9468",camera="B",reason="late"}'
        values: '_x45 1+0x35'
    alert_rule_test:
      - eval_time: 19m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts: []
      - eval_time: 20m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is dropping frames"
              description: "The pick log on cell1:9468 dropped 3 frames in the last 10 minutes (queue full, or a frame not encoded within max_frame_wait_s); pick records are kept, their images are not."
              runbook: "docs/runbooks.md#calwatchpicklogdroppingframes"
      - eval_time: 29m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is dropping frames"
              description: "The pick log on cell1:9468 dropped 3 frames in the last 10 minutes (queue full, or a frame not encoded within max_frame_wait_s); pick records are kept, their images are not."
              runbook: "docs/runbooks.md#calwatchpicklogdroppingframes"
      - eval_time: 36m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts: []
      - eval_time: 47m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell2:9468"}
            exp_annotations:
              summary: "Pick log on cell2:9468 is dropping frames"
              description: "The pick log on cell2:9468 dropped 6 frames in the last 10 minutes (queue full, or a frame not encoded within max_frame_wait_s); pick records are kept, their images are not."
              runbook: "docs/runbooks.md#calwatchpicklogdroppingframes"
      - eval_time: 62m
        alertname: CalwatchPickLogDroppingFrames
        exp_alerts: []

  # Lost picks. cell1: camera A's `overload` appears with its first drop (2 picks at 20 min,
  # no 0 sample before, as the real exporter does for a camera it learns late); camera B's
  # `write_error` is exported at 0 from the start and counts 1 at 60 min. cell2: the write-error
  # counter appears with its first error at 40 min. A frames-only drop on cell3 never fires it.
  - interval: 1m
    input_series:
      - series: 'calwatch_picks_dropped_total{job="calwatch",instance="cell1:9468",camera="A",reason="overload"}'
        values: '_x20 2+0x60'
      - series: 'calwatch_picks_dropped_total{job="calwatch",instance="cell1:9468",camera="B",reason="write_error"}'
        values: '0+0x59 1+0x20'
      - series: 'calwatch_pick_log_write_errors_total{job="calwatch",instance="cell2:9468"}'
        values: '_x40 1+0x40'
      - series: 'calwatch_pick_frames_dropped_total{job="calwatch",instance="cell3:9468",camera="C",reason="late"}'
        values: '_x10 4+0x70'
    alert_rule_test:
      - eval_time: 19m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts: []
      - eval_time: 20m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is losing picks"
              description: "The pick log on cell1:9468 dropped whole picks (queue full or write error: calwatch_picks_dropped_total{reason}) or failed to write its files (calwatch_pick_log_write_errors_total) in the last 10 minutes; those picks have no record at all."
              runbook: "docs/runbooks.md#calwatchpickloglosingpicks"
      - eval_time: 29m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is losing picks"
              description: "The pick log on cell1:9468 dropped whole picks (queue full or write error: calwatch_picks_dropped_total{reason}) or failed to write its files (calwatch_pick_log_write_errors_total) in the last 10 minutes; those picks have no record at all."
              runbook: "docs/runbooks.md#calwatchpickloglosingpicks"
      - eval_time: 35m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts: []
      - eval_time: 39m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts: []
      - eval_time: 40m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch, instance: "cell2:9468"}
            exp_annotations:
              summary: "Pick log on cell2:9468 is losing picks"
              description: "The pick log on cell2:9468 dropped whole picks (queue full or write error: calwatch_picks_dropped_total{reason}) or failed to write its files (calwatch_pick_log_write_errors_total) in the last 10 minutes; those picks have no record at all."
              runbook: "docs/runbooks.md#calwatchpickloglosingpicks"
      - eval_time: 49m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch, instance: "cell2:9468"}
            exp_annotations:
              summary: "Pick log on cell2:9468 is losing picks"
              description: "The pick log on cell2:9468 dropped whole picks (queue full or write error: calwatch_picks_dropped_total{reason}) or failed to write its files (calwatch_pick_log_write_errors_total) in the last 10 minutes; those picks have no record at all."
              runbook: "docs/runbooks.md#calwatchpickloglosingpicks"
      - eval_time: 55m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts: []
      - eval_time: 60m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is losing picks"
              description: "The pick log on cell1:9468 dropped whole picks (queue full or write error: calwatch_picks_dropped_total{reason}) or failed to write its files (calwatch_pick_log_write_errors_total) in the last 10 minutes; those picks have no record at all."
              runbook: "docs/runbooks.md#calwatchpickloglosingpicks"
      - eval_time: 69m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is losing picks"
              description: "The pick log on cell1:9468 dropped whole picks (queue full or write error: calwatch_picks_dropped_total{reason}) or failed to write its files (calwatch_pick_log_write_errors_total) in the last 10 minutes; those picks have no record at all."
              runbook: "docs/runbooks.md#calwatchpickloglosingpicks"
      - eval_time: 75m
        alertname: CalwatchPickLogLosingPicks
        exp_alerts: []

  # Daemon down at 11 min (scrapes fail: up == 0), then gone from service discovery at 30 min.
  - interval: 1m
    input_series:
      - series: 'up{job="calwatch",instance="cell1:9468"}'
        values: '1+0x10 0+0x19'
    alert_rule_test:
      - eval_time: 10m
        alertname: CalwatchDaemonDown
        exp_alerts: []
      - eval_time: 12m
        alertname: CalwatchDaemonDown
        exp_alerts: []
      - eval_time: 14m
        alertname: CalwatchDaemonDown
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "calwatch daemon on cell1:9468 is down"
              description: "Prometheus cannot scrape the calwatch daemon on cell1:9468: no fiducial checks, no pick log, and every other calwatch alert is silent until it is back."
              runbook: "docs/runbooks.md#calwatchdaemondown"
      - eval_time: 20m
        alertname: CalwatchDaemonAbsent
        exp_alerts: []
      - eval_time: 45m
        alertname: CalwatchDaemonAbsent
        exp_alerts:
          - exp_labels: {severity: critical, job: calwatch}
            exp_annotations:
              summary: "No calwatch daemon is being scraped"
              description: "Prometheus has no `up` series for job calwatch at all (scrape config or service discovery lost the target), so nothing about the cell's calibration is being watched."
              runbook: "docs/runbooks.md#calwatchdaemonabsent"

  # Size budget: cell1 sits at 95 % of a 100 GB budget that holds the retention age (normal for
  # retention by size: silent), then the budget turns short at 30 min (fires 15 min later);
  # cell2 runs over its budget (110 %) with a budget that holds the age (fires too).
  - interval: 1m
    input_series:
      - series: 'calwatch_pick_log_used_bytes{job="calwatch",instance="cell1:9468"}'
        values: '95e9+0x90'
      - series: 'calwatch_pick_log_budget_bytes{job="calwatch",instance="cell1:9468"}'
        values: '100e9+0x90'
      - series: 'calwatch_pick_log_budget_short{job="calwatch",instance="cell1:9468"}'
        values: '0+0x29 1+0x60'
      - series: 'calwatch_pick_log_used_bytes{job="calwatch",instance="cell2:9468"}'
        values: '_x50 110e9+0x40'
      - series: 'calwatch_pick_log_budget_bytes{job="calwatch",instance="cell2:9468"}'
        values: '_x50 100e9+0x40'
      - series: 'calwatch_pick_log_budget_short{job="calwatch",instance="cell2:9468"}'
        values: '_x50 0+0x40'
    alert_rule_test:
      - eval_time: 29m
        alertname: CalwatchPickLogNearBudget
        exp_alerts: []
      - eval_time: 44m
        alertname: CalwatchPickLogNearBudget
        exp_alerts: []
      - eval_time: 46m
        alertname: CalwatchPickLogNearBudget
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is within 10 % of its size budget"
              description: "The pick log on cell1:9468 holds 88.48GiB, within 10 % of its size budget (calwatch_pick_log_budget_bytes) while the budget holds less than the retention age at the current rate (calwatch_pick_log_budget_short), or over it: retention by size is deleting picks younger than retention_max_age_s."
              runbook: "docs/runbooks.md#calwatchpicklognearbudget"
      - eval_time: 70m
        alertname: CalwatchPickLogNearBudget
        exp_alerts:
          - exp_labels: {severity: warning, job: calwatch, instance: "cell1:9468"}
            exp_annotations:
              summary: "Pick log on cell1:9468 is within 10 % of its size budget"
              description: "The pick log on cell1:9468 holds 88.48GiB, within 10 % of its size budget (calwatch_pick_log_budget_bytes) while the budget holds less than the retention age at the current rate (calwatch_pick_log_budget_short), or over it: retention by size is deleting picks younger than retention_max_age_s."
              runbook: "docs/runbooks.md#calwatchpicklognearbudget"
          - exp_labels: {severity: warning, job: calwatch, instance: "cell2:9468"}
            exp_annotations:
              summary: "Pick log on cell2:9468 is within 10 % of its size budget"
              description: "The pick log on cell2:9468 holds 102.4GiB, within 10 % of its size budget (calwatch_pick_log_budget_bytes) while the budget holds less than the retention age at the current rate (calwatch_pick_log_budget_short), or over it: retention by size is deleting picks younger than retention_max_age_s."
              runbook: "docs/runbooks.md#calwatchpicklognearbudget"

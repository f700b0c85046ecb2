"""The fault suite: what calwatch survives, one file per kind of fault.

Each test's docstring says the fault tried and what must hold; each fails without the fix it
guards (most came from a red-team run against the daemon on loopback, issue 12). Read this as the
list of what the cell PC can throw at calwatch:

==================================  ===========================================================
file                                fault → what holds
==================================  ===========================================================
test_hardening.py                   the systemd unit's own seccomp filter and DynamicUser →
                                    the daemon starts, checks, logs a pick and stops cleanly
test_http_slow_clients.py           slowloris headers, slow bodies, idle keep-alive, connection
                                    floods, oversized picks → cut within their deadlines, a
                                    normal client still served, SIGTERM prompt
test_http_auth.py                   bearer-token spellings → RFC 7235 case rules, 401 otherwise,
                                    the token never echoed or logged
test_checks_frames.py               1-frame / non-integer checks, a crashing frame source →
                                    refused up front, or a stored, counted ``failed`` check
test_frozen_frames.py               a camera repeating its last buffer → ``failed`` /
                                    ``frozen-frames``, never a falsely low noise floor
test_picklog_time.py                capture times past int64, before 2000, days ahead → 422;
                                    one unencodable pick costs only itself
test_picklog_frames.py              PNG decompression bomb, frames of the wrong size → refused
                                    from the header; no frame held after it is written
test_picklog_ids.py                 control characters in ids → refused; old rows escaped
test_picklog_index.py               out-of-range rows on SQLite and PostgreSQL → each costs
                                    only its own row; the index thread survives
test_picklog_disk.py                disk full (a real tmpfs) → 503 Retry-After, never 202;
                                    checks keep running; writing resumes
test_picklog_repair.py              bit flips mid-file, hostile paths → every intact pick kept
                                    in a verified copy, the original never touched
test_picklog_sigkill.py             SIGKILL at 20 random moments under load → every complete
                                    pick readable after repair (both MCAP readers)
test_picklog_calibration_stamp.py   picks captured before their file opened → every image has
                                    a calibration at or before it, as Foxglove reads it
test_db_outage.py                   the registry database unreachable → checks continue on the
                                    cached calibration set
test_registry_append_only.py        INSERT OR REPLACE, TRUNCATE, UPDATE/DELETE in raw SQL →
                                    refused; a body changed behind the guards never served
test_registry_bad_values.py         NaN, infinity, -1e308 mm, km-long transforms → refused
                                    naming value and units; listings survive old bad rows
test_registry_file_limits.py        /dev/zero, FIFOs, oversized files → refused, bounded memory
test_registry_export.py             unwritable export paths, disk full → one-line error, old
                                    file intact, devices never replaced
test_registry_messages.py           malformed or missing ``--db`` → says what and how to fix
==================================  ===========================================================

Faults tested beside the code they exercise: truncation at every offset and torn message
indexes (``tests/monitor/picklog/test_repair.py``), SIGKILL of the daemon under HTTP pick load
(``tests/monitor/test_daemon_picks.py``), an unreachable index database under pick load
(``tests/monitor/picklog/test_index.py``), hostile API payloads
(``tests/monitor/test_api_fuzz.py``).
"""

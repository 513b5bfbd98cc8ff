# Hardening UI tests: relinking moved inputs, kill -9 during an edit/save/autosave loop
# and recovery, the responsiveness probe (GUI stall and cancel latency of every heavy job run
# through the JobRunner; numbers printed, never asserted). The probe runs the CLI's benchmark
# workloads (app/cli/bench_workloads.h), so the test links the CLI command library.
facadelab_ui_test(ui_harden_test SOURCES harden_test.cpp
  TESTS relinkMissingInputs killDuringEditLoopLosesAtMostOneInterval responsivenessProbe
  LIBS facadelab_cli_commands)
# The probe runs every heavy job twice at the issues' sizes when run by hand; in ctest (CI) it
# uses the smaller --quick inputs (FACADELAB_PROBE_QUICK) to keep the suite short.
set_tests_properties(ui.ui_harden_test.responsivenessProbe PROPERTIES TIMEOUT 600
  ENVIRONMENT "QT_QPA_PLATFORM=offscreen;FACADELAB_PROBE_QUICK=1")

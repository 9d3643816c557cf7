rhp_add_test(test_evaluation SOURCES test_evaluation.cpp test_reporting.cpp DEPS rhp::app
             LABELS "unit;threads")
# The single process group and the byte forms the ranks of `mpirun -np K rhp` exchange.
rhp_add_test(test_process_group SOURCES test_process_group.cpp DEPS rhp::app LABELS unit)

# `rhp arm` against `rhp virtual-arm` over the loopback bus, driven as a user would.
add_test(NAME arm_cli_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/arm_cli_test.sh $<TARGET_FILE:rhp>
                 ${PROJECT_SOURCE_DIR}/config/cell.yaml ${CMAKE_CURRENT_BINARY_DIR}/arm_cli
                 $<TARGET_FILE:rhp-virtual-arm>)
set_tests_properties(arm_cli_end_to_end PROPERTIES LABELS "integration" TIMEOUT 300 RUN_SERIAL TRUE)

# `--heuristic MODEL` through the evaluation harness (builds a model file: links libtorch headers).
rhp_add_test(test_learned_agents SOURCES test_learned_agents.cpp DEPS rhp::app LABELS unit)

# rt's DecisionSource over the planner thread (app wiring); the planner runs on its own thread.
rhp_add_test(test_planner_service SOURCES test_planner_service.cpp DEPS rhp::app LABELS threads)

rhp_add_test(test_daemon SOURCES test_daemon.cpp DEPS rhp::app LABELS "unit")

# `rhp replay`: a session recorded through rhpd's planner service and recording, replayed bit for
# bit; changed searches, damaged records, the playback window and pace; decisions replayed on
# several workers at once (hence also under TSan).
rhp_add_test(test_session_replay SOURCES test_session_replay.cpp DEPS rhp::app
             LABELS "unit;threads")
# `rhp replay --pause`: pause, step and quit from a terminal or a script.
rhp_add_test(test_playback_control SOURCES test_playback_control.cpp DEPS rhp::app
             LABELS "unit;threads")

# The virtual cell's world (follows a joint reader), scene JSON, the scene service's replies.
rhp_add_test(test_virtual_cell SOURCES test_virtual_cell.cpp DEPS rhp::app LABELS "unit;threads")
# Camera perception as rhpd's scene source, on the virtual camera (OpenCV's own threads: not
# under TSan).
rhp_add_test(test_perceived_scene_source SOURCES test_perceived_scene_source.cpp DEPS rhp::app
             LABELS unit)
# Where an executed action's latency goes, stage by stage.
rhp_add_test(test_stage_timing SOURCES test_stage_timing.cpp DEPS rhp::app LABELS unit)

# rhpd end to end on the loopback bus against `rhp virtual-arm` and `rhp virtual-cell`: ready, a
# task through the whole stack, status, refusals, pause/stop, a held planner, a drive fault,
# SIGTERM safe stop with exit 0, the notify protocol, SIGKILL -> drives stop, scenes from the
# virtual cell, a stalled loop -> quick stop and exit 4.
add_test(NAME rhpd_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rhpd_test.sh $<TARGET_FILE:rhpd> $<TARGET_FILE:rhp>
                 ${PROJECT_SOURCE_DIR}/config/cell.yaml ${CMAKE_CURRENT_BINARY_DIR}/rhpd)
set_tests_properties(rhpd_end_to_end PROPERTIES LABELS "e2e" TIMEOUT 900 RUN_SERIAL TRUE)

# `rhp demo` (rhpd against the virtual cell, beside rhp eval) with one task.
add_test(NAME demo_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/demo_test.sh $<TARGET_FILE:rhp>
                 ${CMAKE_CURRENT_BINARY_DIR}/demo)
set_tests_properties(demo_end_to_end PROPERTIES LABELS "e2e" TIMEOUT 400 RUN_SERIAL TRUE)

# `rhp replay` on the session `rhp demo` records: every decision identical, the frames perceived
# again, a changed roll-out count, a window, pacing, --loop, a damaged record and bad options.
add_test(NAME replay_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/replay_test.sh $<TARGET_FILE:rhp>
                 ${CMAKE_CURRENT_BINARY_DIR}/replay)
set_tests_properties(replay_end_to_end PROPERTIES LABELS "e2e" TIMEOUT 300 RUN_SERIAL TRUE)

# `rhp tune-budget` on two candidates with one task each, through rhpd against the virtual cell.
add_test(NAME tune_budget_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tune_budget_test.sh $<TARGET_FILE:rhp>
                 ${CMAKE_CURRENT_BINARY_DIR}/tune_budget)
set_tests_properties(tune_budget_end_to_end PROPERTIES LABELS "e2e" TIMEOUT 700 RUN_SERIAL TRUE)

# rhpd on a real vcan0 inside the VM of tools/vcan_vm.sh (the host kernel has no CAN): the
# drives configured and enabled over SocketCAN, a task acting, SIGTERM -> safe stop and exit 0,
# SIGKILL -> the drives stop on their own. One boot; scratch space is the guest's /run/tmp.
add_test(NAME rhpd_vcan_vm
         COMMAND ${PROJECT_SOURCE_DIR}/tools/vcan_vm.sh --cache ${CMAKE_BINARY_DIR}/vcan-vm
                 --timeout 800 -- ${CMAKE_CURRENT_SOURCE_DIR}/rhpd_vcan_test.sh
                 $<TARGET_FILE:rhpd> $<TARGET_FILE:rhp> ${PROJECT_SOURCE_DIR}/config/cell.yaml
                 /run/tmp/rhpd_vcan)
set_tests_properties(rhpd_vcan_vm PROPERTIES LABELS "vcan;e2e" TIMEOUT 900 RUN_SERIAL TRUE)

# The learning pipeline through the command line: collect -> train il -> train ppo (resumed) ->
# eval of the resulting model, on a tiny task set.
add_test(NAME ppo_pipeline_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ppo_pipeline_test.sh $<TARGET_FILE:rhp>
                 ${CMAKE_CURRENT_BINARY_DIR}/ppo_pipeline)
set_tests_properties(ppo_pipeline_end_to_end PROPERTIES LABELS "integration" TIMEOUT 300)

# `mpirun -np 2 rhp eval|collect|train ppo` against one process on the same seeds (equal figures
# and CSVs, shards equal but their planning times, a resumed shared collection, the same PPO log
# and policy, resumed), a bad option and a rank failing alone ending the job promptly.
add_test(NAME mpi_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi_test.sh $<TARGET_FILE:rhp>
                 ${CMAKE_CURRENT_BINARY_DIR}/mpi)
set_tests_properties(mpi_end_to_end PROPERTIES LABELS "mpi;e2e" TIMEOUT 300 RUN_SERIAL TRUE)

rhp_add_test(test_scripted_heuristic SOURCES test_scripted.cpp DEPS rhp::heuristic LABELS unit)
# The learned heuristic (libtorch): abstract image, loss math, network and inference, model files.
# Not labelled "threads": it runs libtorch with 2 OpenMP threads, which TSan cannot follow.
rhp_add_test(test_learned_heuristic
             SOURCES test_learned_image.cpp test_learned_losses.cpp test_learned_network.cpp
                     test_learned_model_file.cpp
             DEPS rhp::heuristic_learned LABELS unit)
rhp_torch_precompiled_headers(test_learned_heuristic)
target_include_directories(test_learned_heuristic PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
set_source_files_properties(test_learned_image.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
# The kinodynamic RRT and the RHP demonstrator, demonstration files and the collection over tasks
# (torch-free).
rhp_add_test(test_rrt SOURCES test_rrt.cpp test_demo_file.cpp test_rhp_demonstrator.cpp
             DEPS rhp::heuristic LABELS unit)
# The pipeline end to end on a tiny task set: collect (RRT) -> imitation learning -> model file.
rhp_add_test(test_imitation SOURCES test_imitation.cpp DEPS rhp::heuristic_learned LABELS unit)
# PPO with the baseline update: config fixtures, transitions and advantages, the loss math at
# the distributions' level, the baseline update's KL term on a real network, roll-outs.
rhp_add_test(test_ppo SOURCES test_ppo.cpp DEPS rhp::heuristic_learned LABELS unit)
target_include_directories(test_ppo PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
# train_ppo end to end on a tiny task set: iterations, files, a resume that continues the run
# exactly, a checkpoint of another configuration refused, the ablation without the update.
rhp_add_test(test_ppo_training SOURCES test_ppo_training.cpp DEPS rhp::heuristic_learned
             LABELS integration)

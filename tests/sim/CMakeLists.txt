efflow_add_test(sim_panda_test panda_test.cc)

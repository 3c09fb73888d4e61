# nonequi with the CPU recipe of flow policies (configs/recipes/cpu_flow.yaml: clean-action
# prediction, time embedding scale 1), as efficientflow_cpu departs from efficientflow: the
# flow methods of the v2 ablation (configs/sweeps/ablation_state_v2.yaml) share one recipe.
defaults: [nonequi, ../recipes/cpu_flow]

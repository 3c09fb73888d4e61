# Low-dim state observations (the default): the task file's data.obs_keys (object and
# end-effector poses), read from its dataset; the networks are configs/networks/*_state.yaml.
{}

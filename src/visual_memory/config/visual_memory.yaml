# Parameters of memory_node with their defaults (generated once from the
# node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/visual_memory/config/visual_memory.yaml
/visual_memory:
  ros__parameters:
    use_sim_time: true
    n_particles: 500  # particles per entity; in [10, 100000]
    resample_ess_fraction: 0.5  # resample when ESS < this fraction of the particles; in [0.0, 1.0]
    diffusion_after_s: 1.5  # an entity unseen this long (s) starts to diffuse; in [0.0, 600.0]
    diffusion_sigma_m: 0.01  # std dev (m) of the diffusion per interval; in [0.0, 0.5]
    noise_factor: 1.0  # k: scales the observation model's std devs (trial conditions override); in [0.1, 10.0]
    border_cut_sigma_m: 0.02  # extra std dev (m) of a partial view (cut by the image border, or occluded by a held object: new entities only, unless update_on_occluded); in [0.0, 1.0]
    update_on_occluded: false  # reweight known entities on views occluded by a held object too (their bias repeats at every look, so the default skips them); true or false
    seed: 0  # seed of the filter's random numbers; in [0, 2147483647]
    model_file_table: ""  # observation model JSON of the table depth plane ('' = the shipped one); any value of its type
    model_file_mid_height: ""  # observation model JSON of the mid_height depth plane ('' = the shipped one); any value of its type
    publish_rate_hz: 5.0  # rate (sim time) of belief publication and diffusion; in [0.1, 200.0]

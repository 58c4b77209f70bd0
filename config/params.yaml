# Parameters of every cml_maze_ros node, in the ROS 2 params-file format:
#   python -m cml_maze_ros.ros.nodes.<node> --ros-args --params-file config/params.yaml
# `/**` matches every node in every namespace. Keep the types as written (integers
# without a decimal point, floats with one): rclpy rejects a YAML 0 for a parameter
# declared with a float default.
/**:
  ros__parameters:
    d: 1000               # hypervector length
    seed: 0               # seed of the hypervector codebooks and CML initialisation
    theta: 0.1            # recovery threshold θ (cosine similarity, Eq. 11)
    phi: 0.9              # similarity threshold φ
    rows: 10              # generated maze size (ignored when maze_file is set)
    cols: 20
    maze_file: ''         # maze text file (mazes/*.txt); '' = generate from maze_seed
    maze_seed: 0          # seed of the generated maze
    maze_kind: ''         # generated maze kind: '' = paper (the paper-class maze), rooms, labyrinth, braid, field, caves
    maze_size: ''         # generated maze size 'RxC', e.g. '21x41' (sets rows/cols for every node); '' = rows, cols
    maze_density: 0.15    # wall density of maze_kind field, 0.0 to 0.6
    world: ''             # '' = maze_file / maze_seed; 'minigrid:<ENV_ID>' = host a Minigrid/BabyAI env (rows/cols from it)
    world_seed: 0         # env.reset(seed=...) of a minigrid world
    encoding: 'ours'      # position encoding of the map
    policy: 'k t h'       # initial policy (object letters or names, visiting order); '' = wait; 'mission' = a minigrid world's goal sequence
    step_period: 0.0      # seconds between moves (0.0 = as fast as possible)
    wait_for_listener: 5.0  # executive: with a policy parameter, wait up to this long (s) for a status subscriber before the first move
    wait_for_listeners: 1 # executive: ... for this many status subscribers (cml-maze record: 2, the launcher's and the recorder's)
    state_dir: ''         # folder where each node saves its run state (resumed after a crash); '' = none
    standard_topics: true # also publish occupancy, path, planned_path, markers, pose_stamped (RViz2 / Foxglove)
    resolution: 1.0       # metres per cell of the map-frame topics
    knowledge: 'given'    # 'given' = the layout's object graph and positions; 'explore' = sensors only, C_O and map learned online
    view_radius: 0        # knowledge explore: cells in line of sight within this radius are seen (0 = touch and own cell)
    progress_timeout: 30.0  # executive: a running policy with no move and no event this long (s) is re-planned from the robot's cell, then failed; 0.0 = off
    auth_key_file: ''     # a key file (mode 0600, >= 32 bytes): sign every message, drop unsigned / wrongly signed / replayed ones (docs/security.md); '' = off
    executor: 'events'    # rclpy executor of each node: 'events' (C++ EventsExecutor) or 'single' (SingleThreadedExecutor)

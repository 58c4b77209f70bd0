# The one machine-readable definition of every topic of the cml_maze_ros node graph.
#
# Read by cml_maze_ros/ros/ros_io.py (qos_for, msg_type_for, full_name, make_publisher, ...);
# `python -m cml_maze_ros.ros.ros_io --markdown` renders it as the topic table of docs/topics.md.
# Nodes never spell a topic name, type or QoS themselves: they ask ros_io.
#
# Fields of a topic:
#   name         relative name; resolved under `namespace` (or the node's namespace, if any)
#   type         ROS interface, pkg/msg/Type
#   qos          durability (transient_local | volatile), reliability (reliable | best_effort),
#                depth (KEEP_LAST history depth), best_effort_for (optional: subscribers
#                that read a reliable topic best-effort, see the QoS rules)
#   layout       arrays only: one entry per MultiArrayLayout dimension, outermost first;
#                size is an integer or the name of a parameter in config/params.yaml (d)
#                or null (any length; the publisher states it in layout.dim[i].size)
#   values       bipolar (+-1 int8) | binary (0/1 int8) | real (finite float32)
#                | json (String holding one JSON object) | text (plain String) | point
#                | occupancy | path | markers | pose_stamped (standard message types in the
#                map frame, for RViz2 / Foxglove / rosbag2; see ros_std.py)
#   seq          how a message is matched to a request:
#                  none         not a request or response
#                  data_offset  layout.data_offset holds the sequence number (see below)
#                  json         the JSON object has an integer "seq" field
#   fields       json topics only: keys of the JSON object (required unless marked optional)
#   publisher    the one node that publishes it (user = a person or script outside the graph)
#   subscribers  nodes that subscribe to it
#   meaning      what a message says
#
# Sequence numbers (request/response over plain topics):
#   * Every requester keeps its own counter, starting at 1 and incremented per request
#     (uint32, wraps to 1 after 2**32 - 1). 0 means "not a request / unsolicited".
#   * A response echoes the seq of the request it answers; the requester drops responses
#     whose seq is not its latest outstanding request (stale or duplicate).
#   * On std_msgs *MultiArray topics the seq travels in MultiArrayLayout.data_offset.
#     In this package data_offset never means padding: data always starts at index 0
#     and holds exactly prod(dim[i].size) elements. ros_io's encoders/decoders do this;
#     use ros_io.msg_seq(msg) to read it.
#   * On JSON topics the seq is the "seq" field.
#   On state topics (accepted_policy, map) the seq is a revision counter.
#
# QoS rules:
#   * Subscribers to user-facing input topics are VOLATILE, which matches any publisher
#     (`ros2 topic pub` with either durability). Publishers of state are TRANSIENT_LOCAL,
#     which matches any subscriber and hands the latest value to late joiners.
#   * Idempotent requests (grid_target, object_query) are latched TRANSIENT_LOCAL depth 1,
#     so a respawned planner picks up the request in force; the requester ignores a
#     duplicate answer by its seq. `move` is not idempotent and stays VOLATILE, so a
#     respawned maze_sim never replays an old move.
#   * Publisher and subscriber of a topic use the same profile (ros_io.qos_for), except
#     the subscribers a topic's best_effort_for lists: the move hop (grid_planner's move
#     to maze_sim, maze_sim's move_result to grid_planner) is read best-effort, because
#     grid_planner re-sends a move left unanswered after a timeout that follows the
#     measured round trip (retry.py) and maze_sim executes one seq once and answers a
#     re-send with the same result. On a lossy link a reliable reader waits for the
#     writer's next heartbeat to repair a lost sample, and delivers nothing after it
#     until then; a re-send repairs it in one round trip. The writers stay reliable, so
#     every other reader (executive, launcher, users) still gets every move_result.
#
# Conventions: pose x = column, y = row (z = 0); cell (0, 0) is the top-left cell;
# moves and touch use the order E, S, N, W everywhere. The standard map-frame topics
# (occupancy, path, planned_path, markers, pose_stamped) use frame "map", one cell =
# `resolution` metres, x east, y up: cell (row, col) is at x = (col + 0.5) * resolution,
# y = (rows - row - 0.5) * resolution, so the map reads like the maze text (ros_std.py).

version: 1
namespace: /cml_maze

topics:

  # ---- user-facing (fixed names) ---------------------------------------------------

  - name: policy
    type: std_msgs/msg/Int8MultiArray
    qos: {durability: volatile, reliability: reliable, depth: 10}
    layout: [{label: d, size: d}]
    values: bipolar
    seq: none
    publisher: user
    subscribers: [executive]
    meaning: >-
      A new policy as a bipolar hypervector of length d (the ordered sequence of goal
      objects, encoded as in the paper). The executive validates it and, if accepted,
      republishes it on accepted_policy.

  - name: policy_names
    type: std_msgs/msg/String
    qos: {durability: volatile, reliability: reliable, depth: 10}
    values: text
    seq: none
    publisher: user
    subscribers: [executive]
    meaning: >-
      A new policy as space-separated object names or their initials, in visiting order,
      e.g. "k t h", "key treasure home" or "charger door12 h" (longer names from the maze
      file's legend). Only real objects can be goals, never landmarks. The executive
      encodes it into a hypervector.

  - name: close_door
    type: std_msgs/msg/String
    qos: {durability: volatile, reliability: reliable, depth: 10}
    values: text
    seq: none
    publisher: user
    subscribers: [maze_sim, object_planner, executive]
    meaning: >-
      Name of a door to close: its letter (e.g. "a") or long name ("door_a"). maze_sim changes the world (and republishes layout); the
      agent only learns of it by touch. The executive reports it on status.

  - name: open_door
    type: std_msgs/msg/String
    qos: {durability: volatile, reliability: reliable, depth: 10}
    values: text
    seq: none
    publisher: user
    subscribers: [maze_sim, object_planner, executive]
    meaning: Name of a door to open (see close_door).

  - name: move_object
    type: std_msgs/msg/String
    qos: {durability: volatile, reliability: reliable, depth: 10}
    values: text
    seq: none
    publisher: user
    subscribers: [maze_sim, executive]
    meaning: >-
      "<name> <row> <col>", name = letter or long name (e.g. "k 3 4" or "key 3 4"): move an object to a free cell. maze_sim changes the world and
      republishes layout; the executive reports it on status.

  - name: status
    type: std_msgs/msg/String
    qos: {durability: transient_local, reliability: reliable, depth: 50}
    values: json
    seq: json
    fields:
      state: "event: started | policy_accepted | policy_rejected | subgoal | subgoal_reached | goal_reached | replanning | world_changed | graph_changed | complete | failed"
      seq: event counter of the publisher, from 1
      stamp: seconds since the epoch (float)
      node: "optional: node the event is about"
      message: "optional: human-readable line"
    publisher: executive
    subscribers: [launcher, user]
    meaning: >-
      One JSON object per event, e.g. {"state": "goal_reached", "seq": 7, "stamp": 1.7e9,
      "goal": "k", "row": 3, "col": 4}. Extra keys are allowed. "complete" ends a run
      successfully, "failed" ends it unsuccessfully (launcher --exit-on-complete exits
      0 / 1 on them). Latched with depth 50 so a late listener sees the recent history.

  - name: pose
    type: geometry_msgs/msg/PointStamped
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: point
    seq: none
    publisher: maze_sim
    subscribers: [executive, grid_planner, launcher, user]
    meaning: >-
      Agent position after every move and at start, point x = column, y = row, z = 0
      (frame map, stamped when published; with --auth the tag follows frame_id).

  # ---- state owned by the executive (latched) ---------------------------------------

  - name: accepted_policy
    type: std_msgs/msg/Int8MultiArray
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    layout: [{label: d, size: d}]
    values: bipolar
    seq: data_offset
    publisher: executive
    subscribers: [launcher, user]
    meaning: >-
      The policy hypervector the executive is executing; data_offset = policy revision.

  - name: map
    type: std_msgs/msg/Int8MultiArray
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    layout: [{label: map, size: null}, {label: d, size: d}]
    values: bipolar
    seq: data_offset
    publisher: executive
    subscribers: [launcher, user]
    meaning: >-
      The map (bundle of object ⊙ position bindings, Eq. 16-17, for every node of C_O:
      objects and landmarks) as currently learned, a (k, d) array: one row per bundle,
      k = 1 unless the maze has more nodes than one bundle holds at this d and θ
      (mapping.map_capacity: 12 at d = 1000, θ = 0.1; one bundle more while an entry does
      not answer both ways); data_offset = map revision, incremented on every change.

  # ---- internal ---------------------------------------------------------------------

  - name: layout
    type: std_msgs/msg/String
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: json
    seq: json
    fields:
      seq: layout revision, from 1, incremented on every door/object change
      rows: number of rows
      cols: number of columns
      maze: "the grid in the maze text format of core/world.py (Maze.to_text): '#' wall, '.' free, a lowercase letter per object, UPPERCASE = closed door, then one '; object NAME at ROW COL' legend line per object with a longer name; rows joined by newlines"
      objects: "{name: [row, col]} for every object, doors included"
      doors: "list of door names"
      closed_doors: "list of closed door names"
      graph: "optional (maze worlds): C_O's object-level graph as maze_sim derived it (core/landmarks.py), {landmarks: {name: [row, col]}, edges: [[a, b], ...], weights: [moves, ...]}; nodes are the objects plus the landmarks (ids lm<row>_<col>), re-derived after every world edit, landmarks kept"
      robot: "optional: [row, col] of the agent"
      edges: "optional: [[a, b], ...] the world's own object graph (a Minigrid world); object_planner then uses it instead of line of sight"
      minigrid: "optional: the Minigrid episode {env_id, env_seed, env_steps, reward, terminated, truncated, success, mission} (world: minigrid:<ENV_ID>)"
      closed_nodes: "optional: objects other than doors closed in C_O's gating (a Minigrid world: spots to put a blocker down on, open only while one is the goal)"
      heading: "optional: the agent's heading where turning costs steps (Minigrid agent_dir: 0 E, 1 S, 2 W, 3 N); grid_planner then gates each move by 1 / (1 + its turns)"
    publisher: maze_sim
    subscribers: [executive, object_planner, grid_planner, launcher]
    meaning: >-
      The whole world as maze_sim holds it (maze, doors, objects) and the object-level
      graph C_O plans over (objects and landmarks), latched; republished on every change.
      Ground truth for the live view and for the executive's object positions; the agent's
      own knowledge lives in map. With knowledge:=explore it carries no graph and the
      agent's nodes read nothing of the maze from it (they get observation).

  - name: touch
    type: std_msgs/msg/Int8MultiArray
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    layout: [{label: direction, size: 4}]
    directions: [E, S, N, W]
    values: binary
    seq: none
    publisher: maze_sim
    subscribers: [grid_planner]
    meaning: >-
      Touch sensors g at the current cell (paper Eq. 15, core/world.py Maze.touch), in
      the order [E, S, N, W]: 1 = that move is open, 0 = blocked (wall, closed door or
      border). Published at start and after every move; latched.

  - name: move
    type: std_msgs/msg/String
    qos: {durability: volatile, reliability: reliable, depth: 10, best_effort_for: [maze_sim]}
    values: json
    seq: json
    fields:
      move: "one of E, S, N, W, or null: no move, only the action at an arrival if the robot is where one is made (a Minigrid world; grid_planner sends it when every move is blocked; maze_sim waits a step for moving obstacles, else the run fails boxed in)"
      seq: move counter of grid_planner, from 1
      target_seq: "optional: seq of the grid_target this move works towards"
    publisher: grid_planner
    subscribers: [maze_sim]
    meaning: >-
      Request one step, e.g. {"move": "E", "seq": 12, "target_seq": 3}. maze_sim answers
      every move on move_result with the same seq. Volatile: never replayed.

  - name: move_result
    type: std_msgs/msg/String
    qos: {durability: volatile, reliability: reliable, depth: 10, best_effort_for: [grid_planner]}
    values: json
    seq: json
    fields:
      seq: seq of the move answered
      row: row after the move
      col: column after the move
      touch: "[E, S, N, W] touch sensors after the move (1 = open, 0 = blocked)"
      accepted: "true if the agent moved, false if blocked or malformed"
      error: "null, or why the move was refused (e.g. \"blocked\", \"bad direction 'X'\")"
      heading: "optional: the agent's heading after the move, as in layout"
      target_seq: "optional: the target_seq of the move answered"
      seen: "optional (a Minigrid world): [row, col] of the map query after the action at an arrival (the leg's subgoal, faced, picked up, opened or put down next to); the leg is done and grid_planner waits for the next grid_target"
      failed: "optional: true when an action did not do what it should (the executive fails the run with error)"
      layout_seq: "optional: the seq of the layout this answer follows (maze_sim publishes an edit's layout first; a reader takes the answer once it has that layout)"
    publisher: maze_sim
    subscribers: [grid_planner, executive, launcher]
    meaning: >-
      maze_sim's answer to one move, e.g. {"seq": 12, "row": 3, "col": 5,
      "touch": [1, 0, 1, 1], "accepted": true, "error": null}.

  - name: leg
    type: std_msgs/msg/String
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: json
    seq: json
    fields:
      seq: "the seq of the grid_target this leg goes with"
      subgoal: "the subgoal's letter, or null"
      goal: "the goal's letter, or null"
      reached: "the goals reached so far, in order (letters)"
      row: "optional: row of the subgoal's cell"
      col: "optional: column of the subgoal's cell"
    publisher: executive
    subscribers: [maze_sim]
    meaning: >-
      A Minigrid world only: the leg the executive sends C_P on, published before its
      grid_target, e.g. {"seq": 4, "subgoal": "a", "goal": "c", "reached": ["b"],
      "row": 3, "col": 4}. maze_sim reads from it what the plan's verb asks at the
      arrival (pick up, open, put next to, go to) and acts there before and after each
      move of that target_seq (a move of a newer target_seq waits for its leg). Latched,
      so a respawned maze_sim knows the leg.

  - name: grid_target
    type: std_msgs/msg/Float32MultiArray
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    layout: [{label: d, size: d}]
    values: real
    seq: data_offset
    publisher: executive
    subscribers: [grid_planner]
    meaning: >-
      Target grid state p* (the position of the next subgoal) for the grid-level CML;
      data_offset = target seq. Latched so a respawned grid_planner resumes it.

  - name: grid_state
    type: std_msgs/msg/Float32MultiArray
    qos: {durability: volatile, reliability: reliable, depth: 10}
    layout: [{label: d, size: d}]
    values: real
    seq: data_offset
    publisher: grid_planner
    subscribers: [user]
    meaning: >-
      Predicted grid state p_{t+1} after the chosen move; data_offset = seq of the
      grid_target being worked on.

  - name: object_query
    type: std_msgs/msg/Int8MultiArray
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    layout: [{label: query, size: 2}, {label: d, size: d}]
    rows: [target, current]
    values: bipolar
    seq: data_offset
    publisher: executive
    subscribers: [object_planner]
    meaning: >-
      One request to the object-level CML, a (2, d) row-major array: row 0 = target
      object o*, row 1 = current object o_t (data is o* followed by o_t, 2d long);
      data_offset = query seq. Latched so a respawned object_planner answers it.
      The executive asks one leg ahead: right after it accepts a subgoal it queries
      (goal, that subgoal), so the answer is at hand when the robot arrives there;
      a policy, door or layout change drops that answer and the arrival asks again.

  - name: subgoal
    type: std_msgs/msg/Int8MultiArray
    qos: {durability: volatile, reliability: reliable, depth: 10}
    layout: [{label: d, size: d}]
    values: bipolar
    seq: data_offset
    publisher: object_planner
    subscribers: [executive]
    meaning: >-
      Next object subgoal ô_{t+1} answering an object_query; data_offset = its seq.

  - name: edge_action
    type: std_msgs/msg/Float32MultiArray
    qos: {durability: volatile, reliability: reliable, depth: 10}
    layout: [{label: a, size: null}]
    values: real
    seq: data_offset
    publisher: object_planner
    subscribers: [user]
    meaning: >-
      Action vector of the object-level CML for the same query (its utility per
      edge/action; length fixed by the object CML and stated in layout.dim[0].size);
      data_offset = the object_query seq it answers. Published for users and
      diagnostics (`cml-maze echo edge_action`); the executive needs only subgoal.

  - name: planner_error
    type: std_msgs/msg/String
    qos: {durability: volatile, reliability: reliable, depth: 10}
    values: json
    seq: json
    fields:
      seq: seq of the object_query that could not be answered
      error: "why, e.g. \"unreachable: treasure cannot be reached from key with the doors open now\""
    publisher: object_planner
    subscribers: [executive]
    meaning: >-
      object_planner's answer when no subgoal exists (the goal is unreachable with the
      current gating, or the query names no known object); the executive fails the run
      with this reason on status.

  # ---- knowledge: explore ------------------------------------------------------------

  - name: observation
    type: std_msgs/msg/String
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: json
    seq: json
    fields:
      seq: seq of the move this reading follows (0 at start and after a respawn)
      moves: maze_sim's count of accepted moves
      cell: "[row, col] of the robot"
      touch: "[E, S, N, W] touch sensors (1 = open, 0 = blocked)"
      here: the object on the robot's cell, or null
      seen: "the cells in view (view_radius, line of sight): [[row, col, free (0/1), object or null], ...]"
    publisher: maze_sim
    subscribers: [executive]
    meaning: >-
      With knowledge:=explore, the agent's only input from the world (core/belief.py
      Sensors): touch, the object on its cell and the cells in view, at start and after
      every move; latched, so a respawned executive reads where the robot is. (layout is
      still published, for the launcher's view and users; the agent's nodes do not read
      the maze from it.)

  - name: discoveries
    type: std_msgs/msg/String
    qos: {durability: transient_local, reliability: reliable, depth: 2000}
    values: json
    seq: json
    fields:
      seq: number of the discovery, from 1 (each one changes the learned C_O)
      kind: "node (an object or landmark found) | edge (a traversal trained an edge by the delta rule, or measured a known one shorter)"
      name: "optional, node: its name (objects by letter, landmarks lm<row>_<col>)"
      cell: "optional, node: [row, col]"
      replaces: "optional, node: the landmark on that cell that the object found there now names"
      a: "optional, edge: the node the traversal started at"
      b: "optional, edge: the node it ended at"
      moves: "optional, edge: the moves the traversal took"
      weight: "optional, edge: the edge's length now (the shortest traversal measured)"
      nodes: number of nodes of the learned C_O after it
      edges: number of edges after it
    publisher: executive
    subscribers: [object_planner, user]
    meaning: >-
      With knowledge:=explore, every change of the learned C_O in the order made
      (core/explore_log.py): object_planner replays them (same calls, same delta-rule
      actions) and saves them, so its C_O is the executive's. Latched with a deep history,
      and republished in full by a respawned executive, so a respawned object_planner
      catches up; `cml-maze echo discoveries` shows the graph growing.

  # ---- standard message types (RViz2, Foxglove, rosbag2) --------------------------
  # Published unless the parameter standard_topics is false.

  - name: occupancy
    type: nav_msgs/msg/OccupancyGrid
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: occupancy
    seq: none
    publisher: maze_sim
    subscribers: [user]
    meaning: >-
      The maze as an occupancy grid in frame map: walls and closed doors 100, free 0,
      one cell = resolution metres (parameter, default 1.0). Latched; republished on every
      world edit.

  - name: pose_stamped
    type: geometry_msgs/msg/PoseStamped
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: pose_stamped
    seq: none
    publisher: maze_sim
    subscribers: [user]
    meaning: The robot's cell centre in frame map, stamped, after every move and at start.

  - name: path
    type: nav_msgs/msg/Path
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: path
    seq: none
    publisher: maze_sim
    subscribers: [user]
    meaning: >-
      The executed path since the run started: one pose per cell entered, the start
      included, each stamped with the time of its move. Latched; republished at most ten
      times a second while the robot moves (every move is in the next one).

  - name: planned_path
    type: nav_msgs/msg/Path
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: path
    seq: none
    publisher: grid_planner
    subscribers: [user]
    meaning: >-
      Where the grid CML means to go on the current leg: its route to the target p*,
      planned in imagination by feeding each predicted state p_{t+1} back (Fig. 3b), with
      the touch sensors of the layout's maze. Published for every new grid_target (not
      with knowledge:=explore: the maze is unknown there).

  - name: markers
    type: visualization_msgs/msg/MarkerArray
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    values: markers
    seq: none
    publisher: executive
    subscribers: [user]
    meaning: >-
      Every object and landmark of C_O as a marker with a text label (its name), one
      namespace per kind (objects, doors, closed_doors as dark red cubes, landmarks), a
      disc under the current goal (namespace goal, red) and subgoal (subgoal, orange).
      Republished when the goal, subgoal or world changes; the first marker (DELETEALL)
      clears the previous set.

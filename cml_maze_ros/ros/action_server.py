"""The executive's ROS 2 interfaces beyond its topics: the RunPolicy action
(``run_policy``), the typed status (``status_msg``, cml_maze_interfaces/Status, beside the
JSON ``status``) and the standard services ``get_map`` (nav_msgs/GetMap) and ``get_plan``
(nav_msgs/GetPlan).

Every decision is core.policy_goal.PolicyGoals' (which goal runs, its feedback, its
result) and core.route_plan.RoutePlanner's (the imagined route); this converts requests,
forwards them, and answers with what they queue. The executive node calls :meth:`observe`
with what its module queued before publishing it.
"""
from __future__ import annotations

import time

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future

from ..core.cml import PlanningError
from ..core.policy_goal import PolicyGoals
from . import interface_msgs, ros_io

ACTION_NAME = 'run_policy'
STATUS_TOPIC = 'status_msg'


def interfaces_available() -> bool:
    """True when cml_maze_interfaces imports (scripts/setup_env.sh builds it into the venv;
    colcon builds it beside this package); without it the executive serves its topics
    only, and says so."""
    try:
        interface_msgs.run_policy_type()
        interface_msgs.status_type()
    except ImportError as err:
        import sys
        print(f'[executive] warning: no RunPolicy action, status_msg or services: {err} '
              '(run scripts/setup_env.sh)', file=sys.stderr)
        return False
    return True


class ExecutiveInterfaces:
    """RunPolicy, status_msg, get_map and get_plan on the executive ``node`` (its
    ExecutiveModule is ``node.logic``; ``node.publish()`` sends what the module queued)."""

    def __init__(self, node):
        self.node = node
        self.goals = PolicyGoals(node.logic)
        self.handles: dict = {}            # goal id -> (goal handle, Future of its result)
        self.timer = None
        self.resolution = float(node.params['resolution'])
        self.status_pub = node.create_publisher(interface_msgs.status_type(), STATUS_TOPIC,
                                                ros_io.qos_for('status'))
        self.server = None                 # served from the first layout on (serve)
        if hasattr(node, 'on_active'):     # a managed node: and once it is active
            node.on_active.append(lambda: self.observe([]))

    def active(self) -> bool:
        return getattr(self.node, 'active', True)

    def serve(self):
        """The action and the services, once the executive has its maze: a client's
        wait_for_server / wait_for_service returns when a goal can run."""
        node = self.node
        self.server = ActionServer(
            node, interface_msgs.run_policy_type(), ACTION_NAME,
            execute_callback=self.execute, goal_callback=self.on_goal,
            cancel_callback=self.on_cancel)
        from nav_msgs.srv import GetMap, GetPlan
        node.create_service(GetMap, 'get_map', self.on_get_map)
        node.create_service(GetPlan, 'get_plan', self.on_get_plan)

    # --- the module's outputs ---------------------------------------------------------
    def observe(self, outputs):
        """What the module queued, before the node publishes it: the typed status of each
        status event, and the running goal's feedback or end."""
        for out in outputs:
            if out[0] == 'status':
                self.status_pub.publish(interface_msgs.status_to_typed_msg(out[1], out[2], out[3]))
        if self.server is None and self.node.logic.ex is not None and self.active():
            self.serve()
        if self.goals.active is not None:
            self.goals.observe(outputs, time.monotonic())
            self.flush()

    def flush(self):
        rows = self.rows()
        for out in self.goals.take():
            entry = self.handles.get(out[1])
            if entry is None:
                continue
            handle, future = entry
            if out[0] == 'feedback':
                handle.publish_feedback(interface_msgs.feedback_to_msg(out[2], rows, self.resolution))
                continue
            del self.handles[out[1]]
            outcome, result = out[2], interface_msgs.result_to_msg(out[3])
            if outcome == 'succeeded':
                handle.succeed()
            elif outcome == 'canceled' and handle.is_cancel_requested:
                handle.canceled()
            else:
                handle.abort()
            future.set_result(result)
        if self.goals.active is None and self.timer is not None:
            self.timer.cancel()
            self.node.destroy_timer(self.timer)
            self.timer = None

    def rows(self) -> int:
        world = self.node.logic.world
        return int(world[0].rows) if world is not None else int(self.node.params['rows'])

    def tick(self):
        self.goals.tick(time.monotonic())
        self.flush()

    # --- RunPolicy ----------------------------------------------------------------------
    def on_goal(self, request):
        """Accept a goal whose policy the executive can run; refuse one it cannot, with the
        reason on status (input_rejected) and in the log."""
        try:
            if not self.active():
                raise ValueError('the executive is not active (cml-maze lifecycle executive)')
            self.goals.check(*interface_msgs.goal_to_args(request))
        except ValueError as err:
            self.node.logic.reject('run_policy goal', err)
            self.node.publish()
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def execute(self, handle):
        gid = bytes(handle.goal_id.uuid)
        future = Future()
        try:
            plan = self.goals.check(*interface_msgs.goal_to_args(handle.request))
        except ValueError as err:                  # the world changed since it was accepted
            handle.abort()
            return interface_msgs.result_to_msg({
                'success': False, 'goals_reached': [], 'moves': 0, 'optimal_moves': -1,
                'reason': str(err)})
        self.handles[gid] = (handle, future)
        self.goals.start(gid, plan, time.monotonic())
        self.flush()                               # the preempted goal's result
        if self.timer is None:
            self.timer = self.node.create_timer(self.goals.period, self.tick)
        self.node.publish()
        return await future

    def on_cancel(self, handle):
        if self.goals.cancel(bytes(handle.goal_id.uuid), time.monotonic()):
            self.node.publish()
            return CancelResponse.ACCEPT
        return CancelResponse.REJECT

    # --- services -----------------------------------------------------------------------
    def on_get_map(self, request, response):
        world = self.node.logic.world
        if world is None:
            self.node.get_logger().warning('get_map: no maze layout yet')
            return response
        return interface_msgs.map_response(world[0], self.node.get_clock().now().to_msg(),
                                           self.resolution, response)

    def on_get_plan(self, request, response):
        """The route the CMLs would take from start to goal, imagined (the robot stays);
        an empty path, with the reason in the log, when there is none."""
        routes = self.goals.routes()
        if routes is None:
            self.node.get_logger().warning('get_plan: no maze layout yet')
            return response
        try:
            start, goal = interface_msgs.plan_request_cells(request, routes.maze.rows,
                                                            self.resolution)
            route = routes.route_to_cell(start, goal)
        except (ValueError, PlanningError) as err:
            self.node.get_logger().warning(f'get_plan: {err}')
            return response
        return interface_msgs.plan_response(route.cells, routes.maze.rows,
                                            self.node.get_clock().now().to_msg(),
                                            self.resolution, response)

"""The four nodes as managed (lifecycle) nodes, as nav2's are: ``managed(NodeClass)`` is the
node class on rclpy's LifecycleNode, with its state machine and the standard services
(``<node>/change_state``, ``get_state``, ``get_available_transitions``, ...).

* **unconfigured**: the process is up with the lifecycle services only;
* **configure**: the node's own construction runs (its parameters, the maze or world, the
  CMLs, its publishers, subscriptions and timers), and it resumes its state file as a
  respawned process always has;
* **activate**: its publishers publish (what configure published goes out now) and its
  timers run;
* **deactivate**: what it would publish is dropped and its timers stop (it still reads
  its inputs, so its view of the run stays current); activate picks up from there (a
  move left unanswered is re-sent by grid_planner's retry timer);
* **cleanup**: everything configure made is destroyed (back to unconfigured; a later
  configure builds it again with the same parameter values);
* **shutdown**: finalized, and the process ends.

With ``lifecycle_autostart`` (the default) a node configures and activates itself at
start, so a node run alone (``ros2 run``) and a respawned process behave as before; the
launcher starts its nodes with ``lifecycle_autostart:=false`` and brings them up itself
(``LifecycleManager``: configure all, then activate in order, and a respawned process
back to active).
"""
from __future__ import annotations

import time
import traceback

AUTOSTART = 'lifecycle_autostart'
ORDER = ('maze_sim', 'object_planner', 'grid_planner', 'executive')   # activation order
TRANSITIONS = ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown')


def managed(node_class):
    """``node_class`` (a Node subclass built in its ``__init__``) as a LifecycleNode whose
    configure transition runs that ``__init__``."""
    from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

    class Base(LifecycleNode):
        """Node.__init__ once: the node class's ``super().__init__(name)`` during configure
        finds the node made already."""

        def __init__(self, node_name, *args, **kwargs):
            if getattr(self, '_lifecycle_made', False):
                return
            self._lifecycle_made = True
            LifecycleNode.__init__(self, node_name, *args, **kwargs)

    class Managed(node_class, Base):
        def __init__(self, node_name: str):
            Base.__init__(self, node_name)
            self.finalized = False
            self.configure_error = None
            self._base = self._entities()              # the lifecycle and parameter services
            self._paused: list = []
            self._held: list = []                      # published before the first activation
            self._active = self.configured = self.ever_active = False
            self.on_active: list = []                  # called at each activation
            self._autostart = autostart = self.declare_parameter(AUTOSTART, True).value
            if autostart:
                self.trigger_configure()
                if self.configure_error is not None:  # a bad parameter: as before, exit 2
                    raise ValueError(self.configure_error)
                self.trigger_activate()

        def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
            if self.has_parameter(name):             # configured before: keep its value
                return self.get_parameter(name)
            return super().declare_parameter(name, value, descriptor, ignore_override)

        def _entities(self) -> set:
            return {id(e) for e in (*self.publishers, *self.subscriptions, *self.timers,
                                    *self.services, *self.clients, *self.waitables)}

        def on_configure(self, state):
            self.configure_error = None
            try:
                node_class.__init__(self)
            except ValueError as err:
                self.configure_error = str(err)
                if not self._autostart:            # (autostart: the process says it and exits)
                    self.get_logger().error(f'configure failed: {err}')
                self.destroy_made()
                return TransitionCallbackReturn.FAILURE
            except Exception:                          # rclpy would swallow it: say what
                self.configure_error = traceback.format_exc(limit=-3)
                self.get_logger().error(f'configure failed:\n{self.configure_error}')
                self.destroy_made()
                return TransitionCallbackReturn.FAILURE
            self.configured = True
            self._gate_publishers()
            return TransitionCallbackReturn.SUCCESS

        @property
        def active(self) -> bool:
            return self._active

        def on_activate(self, state):
            self._active = self.ever_active = True
            held, self._held = self._held, []
            for publish, msg in held:                  # what configure published, in order
                publish(msg)
            for timer in self._paused:
                timer.reset()
            self._paused = []
            for hook in list(self.on_active):
                hook()
            return TransitionCallbackReturn.SUCCESS

        def on_deactivate(self, state):
            self._active = False
            self._paused = [t for t in self.timers if not t.is_canceled()]
            for timer in self._paused:
                timer.cancel()
            return TransitionCallbackReturn.SUCCESS

        def on_cleanup(self, state):
            self.destroy_made()
            self.configured = False
            return TransitionCallbackReturn.SUCCESS

        def destroy_node(self):
            if getattr(self, "configured", False):   # the node class's own teardown too
                return super().destroy_node()
            return LifecycleNode.destroy_node(self)

        def on_shutdown(self, state):
            self._active = False
            self.finalized = True
            return TransitionCallbackReturn.SUCCESS

        def _gate_publishers(self):
            """Every publisher configure made publishes only while the node is active."""
            for pub in self.publishers:
                if id(pub) in self._base or getattr(pub, '_lifecycle_gated', False):
                    continue
                publish = pub.publish

                def gated(msg, publish=publish):
                    if self._active:
                        publish(msg)
                    elif not self.ever_active:         # configure's output: at activation
                        self._held.append((publish, msg))
                pub.publish, pub._lifecycle_gated = gated, True

        def destroy_made(self):
            """Destroy what configure made (the lifecycle services stay)."""
            for entity in list(self.waitables):
                if id(entity) not in self._base and hasattr(entity, 'destroy'):
                    entity.destroy()
            for kind, destroy in ((self.timers, self.destroy_timer),
                                  (self.subscriptions, self.destroy_subscription),
                                  (self.publishers, self.destroy_publisher),
                                  (self.services, self.destroy_service),
                                  (self.clients, self.destroy_client)):
                for entity in list(kind):
                    if id(entity) not in self._base:
                        destroy(entity)
            self._paused = []

    Managed.__name__ = Managed.__qualname__ = f'Managed{node_class.__name__}'
    return Managed


NODE_NAMES = {'ExecutiveNode': 'executive', 'MazeSim': 'maze_sim', 'GridPlanner': 'grid_planner',
              'ObjectPlannerNode': 'object_planner'}


def make(node_class):
    """The node of ``node_class`` for a process: one of the four graph nodes as a managed
    node (configured and activated at once unless ``lifecycle_autostart`` is false), any
    other class as it is."""
    name = NODE_NAMES.get(node_class.__name__)
    if name is None:
        return node_class()
    return managed(node_class)(name)


class LifecycleManager:
    """The launcher's manager, as nav2_lifecycle_manager: every node configured, then
    activated in ORDER; a node whose process (re)started (``pid`` changed) is brought to
    active again. ``node``: an rclpy node to call the services from; ``pids()``: node name
    -> pid of its running process (None while down). Drive it with :meth:`poll`.

    It acts on each node's reported state (get_state), asked again while a node is not
    active: a request to a process that has just (re)started may be lost while DDS
    matches its service, and is then simply asked again."""

    RETRY = 1.0          # s: a request unanswered this long is asked again

    def __init__(self, node, names, pids, namespace: str = '/cml_maze', log=print):
        from lifecycle_msgs.srv import ChangeState, GetState
        self.node, self.pids, self.log = node, pids, log
        self.names = [n for n in ORDER if n in names] + [n for n in names if n not in ORDER]
        ns = '/' + namespace.strip('/')
        self.change = {n: node.create_client(ChangeState, f'{ns}/{n}/change_state') for n in self.names}
        self.get = {n: node.create_client(GetState, f'{ns}/{n}/get_state') for n in self.names}
        self.state = {n: 'unknown' for n in self.names}
        self.pid = {n: None for n in self.names}
        self.pending: dict = {}                  # name -> (future, what, sent at)
        self.failed: dict = {}

    def poll(self, now: float | None = None):
        now = time.monotonic() if now is None else now
        pids = self.pids()
        for name in self.names:
            if pids.get(name) != self.pid[name]:
                self.pid[name] = pids.get(name)
                self.state[name] = 'unknown' if self.pid[name] else 'down'
                self.pending.pop(name, None)
                self.failed.pop(name, None)
        self._answers(now)
        for name in self.names:
            if self.state[name] == 'unconfigured' and name not in self.failed:
                self._send(name, 'configure', now)
            elif self.state[name] == 'unknown':
                self._ask(name, now)
        ready = all(self.state[n] in ('inactive', 'active', 'down') for n in self.names)
        for name in self.names if ready else ():
            if self.state[name] == 'inactive' and name not in self.failed:
                self._send(name, 'activate', now)    # in order: one at a time
            if self.state[name] != 'active':
                break

    def _answers(self, now):
        for name, (future, what, sent) in list(self.pending.items()):
            if not future.done():
                if now - sent > self.RETRY:
                    del self.pending[name]           # lost: ask the state again
                    self.state[name] = 'unknown'
                continue
            del self.pending[name]
            answer = future.result()
            if what == 'get_state':
                self.state[name] = answer.current_state.label if answer else 'unknown'
            elif answer is not None and answer.success:
                self.state[name] = {'configure': 'inactive', 'activate': 'active'}[what]
            else:
                self.failed[name] = what
                self.state[name] = 'unknown'
                self.log(f'lifecycle: {name} refused {what}')

    def _ask(self, name, now):
        from lifecycle_msgs.srv import GetState
        if name not in self.pending and self.get[name].service_is_ready():
            self.pending[name] = (self.get[name].call_async(GetState.Request()), 'get_state', now)

    def _send(self, name, what, now):
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState
        if name in self.pending or not self.change[name].service_is_ready():
            return
        ids = {'configure': Transition.TRANSITION_CONFIGURE, 'activate': Transition.TRANSITION_ACTIVATE}
        request = ChangeState.Request()
        request.transition.id = ids[what]
        self.pending[name] = (self.change[name].call_async(request), what, now)

    def all_active(self) -> bool:
        return all(self.state[n] == 'active' for n in self.names)


class LauncherManager:
    """The launcher's loop hook: a LifecycleManager over the supervisor's processes, on
    its own rclpy node (own context), polled every turn of the launcher's loop."""

    def __init__(self, names, pids, namespace: str | None, log=print):
        self.names, self.pids, self.log = list(names), pids, log
        self.namespace = namespace or topics_namespace()
        self.manager = self.node = self.executor = self.context = None
        self.announced = False

    def __call__(self):
        if self.manager is None:
            self._start()
        self.executor.spin_once(timeout_sec=0.0)
        was = dict(self.manager.state)
        self.manager.poll()
        if self.manager.all_active() and not self.announced:
            self.announced = True
            self.log(f'lifecycle: {", ".join(self.manager.names)} active')
        elif self.announced:
            for name in self.names:
                if self.manager.state[name] == 'active' and was.get(name) != 'active':
                    self.log(f'lifecycle: {name} active again')

    def _start(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('cml_maze_lifecycle_manager', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.manager = LifecycleManager(self.node, self.names, self.pids, self.namespace,
                                        log=self.log)

    def close(self):
        if self.node is not None:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
            import rclpy
            rclpy.try_shutdown(context=self.context)


def topics_namespace() -> str:
    from . import topics
    return topics.namespace()


def start_unconfigured(specs) -> list:
    """The graph's nodes among ``specs`` start unconfigured (lifecycle_autostart:=false),
    for the launcher's LauncherManager to bring up; returns their names."""
    names = [n for s in specs for n in s.runs if n in ORDER]
    for spec in specs:
        if set(spec.runs) & set(names):
            spec.cmd = list(spec.cmd) + ['-p', f'{AUTOSTART}:=false']
    return names

"""Outside nodes in the loop: which graph nodes a run leaves out, and what it waits for.

``aftdo run ... --without position_node,attitude_node`` (launch argument
``without:=position_node,attitude_node``) starts the rest of the graph; the
nodes left out are replaced by nodes of the user's own (docs/contract.md).
Pure Python (no rclpy): the launcher, the launch file, the CLI and the nodes
share it.

* Every started graph node gets ``absent_nodes`` (the left-out names): its
  readiness handshake no longer expects their subscriptions
  (:func:`aftdo_ros.topics.graph_subscribers`).
* ``sim_node`` gets ``ready_markers``: the ``run/ready`` marker subscriptions
  it waits for before tick 0, one per started graph node plus one per
  outside node (``outside_nodes``, default 1 when nodes are left out).
* ``sim_node`` gets ``controller_name``: the name ``run/info`` gives the
  controller (``external`` when both controller nodes are left out), so the
  analysis and the comparison report label the run with it.
"""
from typing import Iterable, Optional, Tuple

from aftdo_ros.core.errors import ConfigError

#: graph nodes a run may leave out (sim_node and the fault injector always run)
REPLACEABLE = ('observer_node', 'position_node', 'attitude_node')
#: the nodes that make up the controller
CONTROLLER_NODES = ('position_node', 'attitude_node')
#: ``run/info`` controller name of a run whose controller nodes are both outside
EXTERNAL = 'external'


def parse_without(text: 'str | Iterable[str] | None') -> Tuple[str, ...]:
    """Return the left-out node names of ``'position_node,attitude_node'`` (validated).

    Raises
    ------
    ConfigError
        A name that is not one of :data:`REPLACEABLE`.
    """
    if text is None:
        return ()
    parts = text.split(',') if isinstance(text, str) else list(text)
    out = []
    for p in (str(x).strip() for x in parts):
        if not p:
            continue
        if p not in REPLACEABLE:
            raise ConfigError(f'without: {p!r} cannot be left out (one of: '
                              f'{", ".join(REPLACEABLE)})')
        if p not in out:
            out.append(p)
    return tuple(out)


def outside_count(without: Tuple[str, ...], outside_nodes: Optional[int] = None) -> int:
    """Return how many outside nodes the run waits for (default 1 when nodes are left out)."""
    if outside_nodes is None:
        return 1 if without else 0
    n = int(outside_nodes)
    if n < 0:
        raise ConfigError(f'outside_nodes: {n} must be >= 0')
    return n


def ready_markers(without: Tuple[str, ...], outside_nodes: Optional[int] = None,
                  graph_marker_nodes: int = 4) -> int:
    """Return the ``run/ready`` markers sim_node waits for.

    Parameters
    ----------
    without : tuple of str
        Left-out graph nodes.
    outside_nodes : int, optional
        Outside nodes (default :func:`outside_count`).
    graph_marker_nodes : int
        Graph nodes that create a marker when all run (the sinks of ``run/ready``).
    """
    return graph_marker_nodes - len(without) + outside_count(without, outside_nodes)


def controller_name(without: Tuple[str, ...], family: str, name: str = '') -> str:
    """Return the controller name ``run/info`` records.

    ``name`` when given; :data:`EXTERNAL` when both controller nodes are left
    out; else the family (``aftdo`` ...).
    """
    if name:
        return str(name)
    if all(n in without for n in CONTROLLER_NODES):
        return EXTERNAL
    return family


def node_params(name: str, without: Tuple[str, ...], outside_nodes: Optional[int],
                family: str, name_override: str = '') -> dict:
    """Return the parameters of graph node ``name`` in a run that leaves ``without`` out.

    Every node: ``absent_nodes``; sim_node also ``ready_markers``,
    ``controller_name`` and ``wait_for_graph_s`` 120 (an outside node is
    started by hand: it gets two minutes to appear).
    """
    params = {'absent_nodes': ','.join(without)}
    if name == 'sim_node':
        params['ready_markers'] = ready_markers(without, outside_nodes)
        params['controller_name'] = controller_name(without, family, name_override)
        params['wait_for_graph_s'] = 120.0
    return params

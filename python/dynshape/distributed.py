"""Plans on a Ray cluster (or a local Ray on one machine): one search split into shards run as
Ray tasks and merged (:func:`plan`), and one plan per scenario for many scenarios
(:func:`plan_many`).

Ray is optional (``pip install ./python[ray]``); it is imported by these functions only. When
Ray is not initialised they start a local one (``ray.init()``: every core of this machine). To
use a cluster, initialise Ray first::

    import ray
    ray.init(address="auto")          # on a node of a running cluster (`ray start --head` ...)
    ray.init(address="ray://HEAD:10001")   # or a cluster's Ray Client address from elsewhere

Every node needs the same ``dynshape`` installed (the merge refuses shards of another version),
and a scenario that names files (a URDF, meshes) needs them at the same paths on every node;
the built-in scenarios need nothing. See ``docs/distributed.md``.
"""

from __future__ import annotations

from typing import Any, List, Optional, Sequence, Union

from . import Plan, Scenario, _native

__all__ = ["plan", "plan_many"]


def _ray() -> Any:
    """The ``ray`` module, initialised (a local Ray when it was not)."""
    try:
        import ray
    except ImportError as e:
        raise ImportError(
            "dynshape.distributed runs on Ray, which is not installed: pip install 'ray[default]' "
            "(or the package's extra: pip install ./python[ray])"
        ) from e
    if not ray.is_initialized():
        ray.init()
    return ray


def _native_task(function: str, *arguments: Any) -> str:
    """Body of every Ray task: the extension's ``function`` (``plan_shard``: a shard file's JSON
    text; ``plan``: a whole plan's) on ``arguments``, on the worker."""
    from dynshape import _native as native

    return getattr(native, function)(*arguments)


def _submit(ray: Any, num_cpus: float, function: str, calls: List[tuple]) -> List[Any]:
    """One Ray task of ``function`` per argument tuple of ``calls``, each reserving ``num_cpus``;
    their object references, in order."""
    task = ray.remote(num_cpus=num_cpus)(_native_task)
    return [task.remote(function, *arguments) for arguments in calls]


def _check_num_cpus(num_cpus: float) -> float:
    if isinstance(num_cpus, bool) or not isinstance(num_cpus, (int, float)) or not num_cpus > 0:
        raise ValueError(f"num_cpus={num_cpus!r}: give the CPUs Ray reserves for each task, a number > 0")
    return float(num_cpus)


def plan(
    scenario: Scenario,
    shards: Optional[int] = None,
    *,
    top: Optional[int] = None,
    paper_literal: bool = False,
    refine: Union[None, bool, int] = None,
    budget: Union[None, int, str] = None,
    refine_evaluations: Optional[int] = None,
    num_cpus: float = 1,
) -> Plan:
    """``scenario.plan(...)`` with its search split into ``shards`` parts, each a Ray task
    (``dynshape plan --shard I/N``), merged here (``dynshape merge``): the same :class:`Plan` as
    :meth:`Scenario.plan` with the same arguments (the same grasps, ``c``, counts and
    refinement; only the timings differ), for any number of shards.

    - ``shards``: the number of parts (1 to the library's maximum); ``None``: the CPUs of the Ray
      cluster.
    - ``top``, ``paper_literal``, ``refine``, ``budget``, ``refine_evaluations``: as
      :meth:`Scenario.plan`; a budget in seconds is refused (a shard searches its whole part).
    - ``num_cpus``: the CPUs Ray reserves for each shard's task (a shard also runs on the
      threads of its node: with ``num_cpus=1`` a node runs one task per core at a time).

    The shards' search runs on the cluster; the merge, with the 3-D planner's last stage and
    the refinement, runs in this process. A failing shard raises its error here (a
    :class:`ScenarioError` for a bad scenario, ``ValueError`` for a refused request), as a Ray
    task error that is also an instance of it.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"plan takes a dynshape.Scenario, not {type(scenario).__name__}")
    ov, asked, starts, budget_text = scenario._plan_arguments(refine, budget, refine_evaluations)
    num_cpus = _check_num_cpus(num_cpus)
    ray = _ray()
    if shards is None:
        shards = max(1, int(ray.cluster_resources().get("CPU", 1)))
    if isinstance(shards, bool) or not isinstance(shards, int) or shards < 1:
        raise ValueError(f"shards={shards!r}: give the number of parts of the search, an int >= 1")
    origin, text, pl = scenario._origin, scenario._text, bool(paper_literal)
    calls = [(origin, text, ov, i, shards, top, pl, (asked, starts), budget_text) for i in range(shards)]
    texts = ray.get(_submit(ray, num_cpus, "plan_shard", calls))
    return scenario._plan_from_json(_native.merge_shards(texts))


def plan_many(
    scenarios: Sequence[Scenario],
    *,
    top: Optional[int] = None,
    paper_literal: bool = False,
    refine: Union[None, bool, int] = None,
    budget: Union[None, int, str] = None,
    refine_evaluations: Optional[int] = None,
    num_cpus: float = 1,
) -> List[Union[Plan, BaseException]]:
    """One ``scenario.plan(...)`` per scenario, each a Ray task, all at once: a list in the order
    of ``scenarios``.

    A scenario that fails does not stop the others: its entry is **the exception it raised**
    (an exception object, not raised): a :class:`ScenarioError` (with ``origin``, ``field``,
    ``problem``, ``fix``) for a scenario that does not build, ``ValueError`` for a request the
    planner refuses, or a ``ray.exceptions.RayError`` when Ray lost or cancelled the task (its
    worker or node died, ``ray.cancel``). Test entries with ``isinstance(r, BaseException)``.

    ``top``, ``paper_literal``, ``refine``, ``budget``, ``refine_evaluations`` are as
    :meth:`Scenario.plan` (a bad value raises at once, before any task runs); ``num_cpus`` as
    :func:`plan`.
    """
    scenarios = list(scenarios)
    for k, s in enumerate(scenarios):
        if not isinstance(s, Scenario):
            raise TypeError(f"plan_many takes dynshape.Scenario objects; scenarios[{k}] is a {type(s).__name__}")
    arguments = [s._plan_arguments(refine, budget, refine_evaluations) for s in scenarios]
    num_cpus = _check_num_cpus(num_cpus)
    ray = _ray()
    calls = [
        (s._origin, s._text, ov, top, bool(paper_literal), (asked, starts), budget_text)
        for s, (ov, asked, starts, budget_text) in zip(scenarios, arguments)
    ]
    refs = _submit(ray, num_cpus, "plan", calls)
    results: List[Union[Plan, BaseException]] = []
    for s, ref in zip(scenarios, refs):
        try:
            results.append(s._plan_from_json(ray.get(ref)))
        except ray.exceptions.RayTaskError as e:
            cause = getattr(e, "cause", None)
            results.append(cause if isinstance(cause, BaseException) else e)
        except ray.exceptions.RayError as e:
            results.append(e)
        except Exception as e:  # noqa: BLE001 - a result that cannot be decoded is this scenario's failure
            results.append(e)
    return results

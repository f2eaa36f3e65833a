"""The combinatorial search's candidates tested on an executor, in chunks, in the search's order.

The search (:func:`empc._combinatorial.search_regions`) keeps one queue of candidates, in the
order it meets them, and takes their outcomes in that order; only the testing moves to the
executor.  :func:`executor_outcomes` sends the queue out in chunks of :data:`TASK_CHUNK` as it
grows, keeps up to :data:`TASKS_PER_WORKER` chunks a worker in flight, and yields the outcomes
chunk by chunk as they come back, in queue order.  So the partition is the serial one, region
for region and in the same order, whatever the executor, its number of workers or the timing
of its tasks; the search's limits are checked on the driver before each candidate, as in the
serial search, and the chunks still in flight when it stops are cancelled.

A task (:func:`evaluate_task`) gets the problem as pickled bytes and a token, and unpickles
it once a worker process (the last problem seen is kept); it sends back the outcomes and the
regions as arrays (:class:`~empc._candidates.PackedOutcomes`,
:class:`~empc._critical_region.RegionBatch`), which the driver turns into outcomes and
:class:`~empc.Region` objects while the workers go on.  The driver's own work is
then the search's bookkeeping, those objects and the feasible set at the end (its support
LPs that no certificate settles, and the redundancy LPs where Qhull fails, on the workers
too).  On a 2-core machine, where that work competes with two workers for the cores, two
processes ran coupled_masses(N=10) 1.67–1.70 times and random_mpc(0, nx=6, N=3) 1.75–1.89
times as fast as one, where two independent serial solves at once reached 1.87–2.10 times
the throughput of one (``benchmarks/RESULTS.md``, session 18's five runs).

A first design cut the parameter set into one box per worker and searched the boxes apart:
on coupled_masses(N=10) the cut crossed 16 % of the regions, which both boxes then found
and one solved again, and two processes took 0.9 times the serial speed; on the 6-state
random_mpc(0, nx=6, N=3), whose regions are long in every direction, 0.5 times
(``benchmarks/RESULTS.md``, sessions 10–13).
"""

import collections
import pickle
import uuid

from ._candidates import evaluate_packed, with_regions

#: Candidates a task tests.  Larger chunks cost less to send; smaller ones keep the workers
#: busy at the start of a search, where the queue is short.
TASK_CHUNK = 256
#: While some workers have no task (between waves, at the start), the candidates not yet sent
#: go out in one shorter chunk a worker without a task, of at least this many candidates, so
#: that no worker waits for a full one: the search's second wave, 44 candidates on
#: coupled_masses(N=10), then goes to both workers.
SHORT_CHUNK = 16
#: Chunks in flight per worker: one being tested, one waiting behind it.
TASKS_PER_WORKER = 2
#: Workers where the executor does not tell its number.
DEFAULT_WORKERS = 2

_PROBLEM = {}  # token -> (P, mpqp): the problem of the worker's last task


def evaluate_task(token, problem, candidates, region_radius, exhaustive):
    """:func:`empc._candidates.evaluate_packed` on a worker: ``problem`` is the pickled
    ``(P, mpqp)`` of the search whose ``token`` it carries."""
    known = _PROBLEM.get(token)  # one dictionary operation: threads of one pool share it
    if known is None:
        known = pickle.loads(problem)
        _PROBLEM.clear()
        _PROBLEM[token] = known
    P, mpqp = known
    return evaluate_packed(P, mpqp, candidates, region_radius, exhaustive)


def executor_outcomes(executor, P, mpqp, queue, region_radius, exhaustive, stats, blocks):
    """Yield the outcome of each candidate of ``queue`` (a list that grows while it is read),
    in order, testing them on ``executor``; counts the tasks in ``stats["tasks"]``, and puts
    each task's :class:`~empc._critical_region.RegionBatch` and its regions in ``blocks``."""
    token = uuid.uuid4().hex
    problem = pickle.dumps((P, mpqp), protocol=pickle.HIGHEST_PROTOCOL)
    n_workers = workers(executor)
    depth = TASKS_PER_WORKER * n_workers
    in_flight = collections.deque()
    sent = 0
    stats["tasks"] = 0

    def send():
        # full chunks while there is room; a share of the rest for each worker that may be idle;
        # any where nothing is in flight
        nonlocal sent
        while len(in_flight) < depth:
            unsent, idle = len(queue) - sent, n_workers - len(in_flight)
            if unsent >= TASK_CHUNK:
                size = TASK_CHUNK
            elif idle > 0 and unsent >= SHORT_CHUNK:
                size = max(SHORT_CHUNK, -(-unsent // idle))
            elif not in_flight and unsent:
                size = unsent
            else:
                return
            chunk = queue[sent:sent + size]
            in_flight.append((executor.submit(evaluate_task, token, problem, chunk, region_radius, exhaustive), chunk))
            sent += len(chunk)
            stats["tasks"] += 1

    try:
        send()
        while in_flight:
            future, chunk = in_flight.popleft()
            packed, batch = future.result()
            regions = batch.regions(P.row_sources, mpqp.nu)
            blocks.append((batch, regions))
            for outcome in with_regions(packed, regions, chunk):
                yield outcome
                if len(in_flight) < depth and len(queue) - sent >= SHORT_CHUNK:  # children were added
                    send()
            send()
    finally:  # the search stopped (a limit), or an error: nothing more is needed
        for future, _ in in_flight:
            future.cancel()


def workers(executor):
    """The executor's number of workers where it tells it (a ``concurrent.futures`` pool, a
    Dask ``ClientExecutor``), else :data:`DEFAULT_WORKERS`."""
    n = getattr(executor, "_max_workers", None)
    if n is None:
        client = getattr(executor, "_client", None)
        try:
            n = sum(client.nthreads().values()) if client is not None else None
        except Exception:  # a client that cannot say: the default
            n = None
    return max(1, int(n)) if n else DEFAULT_WORKERS

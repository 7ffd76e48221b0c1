"""Sweep engine benchmark (prints one JSON object).

* cost of a train cell (40 s record, the reproduction's) with the per-process caches of
  core.memo off ("before": track realisation and matrix exponential rebuilt for every cell)
  and on ("after"), interleaved, best of N, with the plant-build share of a cell;
* cells per second on the same cells with 1 and 2 local workers and on a 2-worker Dask
  LocalCluster (processes, localhost), interleaved rounds, best of N; start-up (pool / cluster
  start, worker warm-up) reported apart;
* Dask overhead per cell against the local engine: on the real cells, and on no-op cells
  (the engines' own cost per task); the CPU time a cell takes inside its worker (the same
  work on every engine; on a loaded machine the wall rates mostly show the load).

Usage: .venv/bin/python bench/bench_sweep.py [--rounds N] [--cells N] [--quick]
"""
import json
import os
import sys
import time


def loadavg():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def cell_costs(cells, rounds):
    """Best-of-N wall time per cell with the caches off and on, and the build part."""
    from admt_ros.core import memo
    from admt_ros.models.train import TrainPlant
    from admt_ros.reproduce import train as rt
    rt.warm_up()
    best = {'off': float('inf'), 'on': float('inf'), 'build_off': float('inf'), 'build_on': float('inf')}
    for _ in range(rounds):
        for mode in ('off', 'on'):
            memo.clear_all()
            with memo.enabled(mode == 'on'):
                if mode == 'on':          # the caches as a worker has them after the first cell of a group
                    for tr, c, v in cells:
                        rt.run_cell(tr, c, v)
                t0 = time.perf_counter()
                for tr, c, v in cells:
                    rt.run_cell(tr, c, v)
                t = (time.perf_counter() - t0) / len(cells)
                tb0 = time.perf_counter()
                for tr, c, v in cells:
                    params, _ = rt.cell_settings(tr, c, v, 40.0)
                    TrainPlant(**params)
                tb = (time.perf_counter() - tb0) / len(cells)
            best[mode] = min(best[mode], t)
            best[f'build_{mode}'] = min(best[f'build_{mode}'], tb)
    memo.clear_all()
    return {'cell_s_caches_off': best['off'], 'cell_s_caches_on': best['on'],
            'plant_build_s_caches_off': best['build_off'], 'plant_build_s_caches_on': best['build_on'],
            'plant_build_share_caches_off': best['build_off'] / best['off'],
            'plant_build_share_caches_on': best['build_on'] / best['on'],
            'speedup_per_cell': best['off'] / best['on']}


def _noop(x):
    return x


def _timed_cell(item):
    """A train cell, with the CPU time it took in its worker (load-independent, unlike wall time)."""
    from admt_ros.reproduce import train as rt
    c0 = time.process_time()
    rt._grid_cell(item)
    return time.process_time() - c0


def engines_rates(cells, rounds, noop_n):
    import distributed

    from admt_ros.sweep.engine import DaskEngine, LocalEngine
    from admt_ros.reproduce import train as rt
    items = [((tr, c, v), dict(duration=40.0)) for tr, c, v in cells]
    out = {'start_up_s': {}}
    t0 = time.perf_counter()
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                                       dashboard_address=None)
    out['start_up_s']['dask_localcluster_start'] = time.perf_counter() - t0
    engines = {'local_1': LocalEngine(1, warm_up=rt.WARM_UP), 'local_2': LocalEngine(2, warm_up=rt.WARM_UP),
               'dask_localcluster_2': DaskEngine(cluster=cluster, warm_up=rt.WARM_UP)}
    try:
        for name, e in engines.items():
            out['start_up_s'][f'{name}_start_and_warm_up'] = e.start()
        best = {k: float('inf') for k in engines}
        cpu = {k: float('inf') for k in engines}
        best_noop = {k: float('inf') for k in engines}
        for _ in range(rounds):
            for name, e in engines.items():
                t0 = time.perf_counter()
                res = dict(e.run(_timed_cell, items))
                best[name] = min(best[name], time.perf_counter() - t0)
                cpu[name] = min(cpu[name], sum(res.values()) / len(res))
                assert len(res) == len(items)
                t0 = time.perf_counter()
                dict(e.run(_noop, range(noop_n)))
                best_noop[name] = min(best_noop[name], time.perf_counter() - t0)
        n = len(items)
        out['cells_per_s'] = {k: n / v for k, v in best.items()}
        out['worker_cpu_s_per_cell'] = cpu
        out['speedup_2_workers_vs_1'] = {'local': best['local_1'] / best['local_2'],
                                         'dask': best['local_1'] / best['dask_localcluster_2']}
        out['dask_overhead_per_cell_s'] = (best['dask_localcluster_2'] - best['local_2']) / n
        out['noop_task_cost_s'] = {k: v / noop_n for k, v in best_noop.items()}
        out['dask_overhead_per_noop_task_s'] = (best_noop['dask_localcluster_2'] - best_noop['local_2']) / noop_n
    finally:
        for e in engines.values():
            e.close()
        cluster.close()
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    quick = '--quick' in argv
    rounds = int(argv[argv.index('--rounds') + 1]) if '--rounds' in argv else (1 if quick else 3)
    ncells = int(argv[argv.index('--cells') + 1]) if '--cells' in argv else (4 if quick else 12)
    from admt_ros.reproduce import train as rt
    # the reproduction's grid, cells of one (train, class) together as the study runs them
    grid = [(tr, c, v) for tr in ('passenger', 'freight') for c in rt.CLASSES for v in rt.SPEEDS[tr]]
    step = max(1, len(grid) // ncells)
    cells = grid[::step][:ncells]
    out = {'bench': 'sweep', 'cores': os.cpu_count(), 'loadavg_start': loadavg(), 'rounds': rounds,
           'cells': len(cells), 'record_s': 40.0}
    out['train_cell'] = cell_costs(cells[: max(2, len(cells) // 2)], rounds)
    out['engines'] = engines_rates(cells, rounds, noop_n=50 if quick else 200)
    out['loadavg_end'] = loadavg()
    print(json.dumps(out, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""The floors of docs/architecture.md hold: no import circle, no upward import, every unit placed.

Reads every import statement of admt_ros/ with ``ast`` (the ones inside functions too, since a
lazy import is still a dependency) and checks them against the floor table of
docs/architecture.md, the one place the floors are written down. The checker is run on a
copy of the package with a circle and an upward import planted, to show it can fail.
"""
from __future__ import annotations

import ast
import re
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = 'admt_ros'
#: imports that only the ROS floors (ros and above) may make
ROS_IMPORT = re.compile(r'^(rclpy|launch|launch_ros|rosbag2_py|[a-z_]+_(msgs|srvs|interfaces))(\.|$)')


def floors(doc: Path = ROOT / 'docs' / 'architecture.md') -> dict[str, int]:
    """unit -> floor from the table after the ``<!-- floors`` marker."""
    text = doc.read_text()
    start = text.index('<!-- floors')
    out: dict[str, int] = {}
    for line in text[start:].splitlines()[1:]:
        if not line.startswith('|'):
            if out:
                break
            continue
        cells = [c.strip() for c in line.strip('|').split('|')]
        if not cells[0].isdigit():
            continue
        for unit in re.findall(r'`([a-z_]+)`', cells[1]):
            assert unit not in out, f'{unit} is on two floors'
            out[unit] = int(cells[0])
    return out


def modules(pkg_dir: Path) -> dict[str, Path]:
    out = {}
    for p in sorted(pkg_dir.rglob('*.py')):
        parts = list(p.relative_to(pkg_dir.parent).with_suffix('').parts)
        if parts[-1] == '__init__':
            parts = parts[:-1]
        out['.'.join(parts)] = p
    return out


def imports(mods: dict[str, Path]) -> tuple[dict[str, set], dict[str, set]]:
    """(module -> admt_ros modules it imports, module -> third-party top-level names)."""
    edges: dict[str, set] = {}
    third: dict[str, set] = {}
    for m, p in mods.items():
        pkg = m if p.name == '__init__.py' else m.rpartition('.')[0]
        found, ext = set(), set()
        for n in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(n, ast.Import):
                for a in n.names:
                    (found if a.name.split('.')[0] == PKG else ext).add(a.name)
            elif isinstance(n, ast.ImportFrom):
                if n.level:
                    base = pkg.split('.')[:len(pkg.split('.')) - (n.level - 1)]
                    target = '.'.join(base + ([n.module] if n.module else []))
                else:
                    target = n.module or ''
                if target.split('.')[0] != PKG:
                    ext.add(target)
                    continue
                for a in n.names:      # `from pkg import submodule` imports the submodule
                    found.add(f'{target}.{a.name}' if f'{target}.{a.name}' in mods else target)
        deps = set()
        for f in found:
            while f not in mods and '.' in f:
                f = f.rpartition('.')[0]
            # importing a.b.c runs the package a.b's __init__ too (unless m is inside a.b)
            parts = f.split('.')
            for i in range(2, len(parts) + 1):
                anc = '.'.join(parts[:i])
                if anc in mods and not (m == anc or m.startswith(anc + '.')) or anc == f:
                    deps.add(anc)
        edges[m] = {d for d in deps if d != m and d in mods}
        third[m] = ext
    return edges, third


def unit(m: str) -> str:
    parts = m.split('.')
    return parts[1] if len(parts) > 1 else ''


def circles(edges: dict[str, set]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def problems(pkg_dir: Path = ROOT / PKG, floor_of: dict | None = None) -> list[str]:
    floor_of = floors() if floor_of is None else floor_of
    mods = modules(pkg_dir)
    edges, third = imports(mods)
    out = []
    for m in sorted(mods):
        u = unit(m)
        if u and u not in floor_of:
            out.append(f'{m}: unit {u!r} is on no floor of docs/architecture.md')
    for m in sorted(edges):
        fm = floor_of.get(unit(m))
        for d in sorted(edges[m]):
            fd = floor_of.get(unit(d))
            if fm is not None and fd is not None and fd > fm:
                out.append(f'upward import: {m} (floor {fm}) imports {d} (floor {fd})')
        if fm is not None and fm < floor_of['ros']:
            for e in sorted(third[m]):
                if ROS_IMPORT.match(e):
                    out.append(f'{m} (floor {fm}, below ros) imports {e}')
    for c in circles(edges):
        out.append('import circle: ' + ' -> '.join(c))
    return out


def test_the_floors_hold():
    assert problems() == []


def test_the_floor_table_covers_the_package():
    f = floors()
    assert f['core'] == 0 and f['ros'] > f['sweep'] > f['analysis'] > f['models'] > f['core']
    units = {unit(m) for m in modules(ROOT / PKG)} - {''}
    assert units <= set(f), sorted(units - set(f))


def test_the_check_fails_on_a_planted_circle_an_upward_import_and_an_unplaced_unit(tmp_path):
    pkg = tmp_path / PKG
    shutil.copytree(ROOT / PKG, pkg, ignore=shutil.ignore_patterns('__pycache__'))
    assert problems(pkg) == []
    with open(pkg / 'analysis' / 'fmt.py', 'a') as f:          # fmt -> sperling -> fmt
        f.write('\n\ndef _planted():\n    from . import sperling\n    return sperling\n')
    with open(pkg / 'analysis' / 'sperling.py', 'a') as f:
        f.write('\n\ndef _planted():\n    from .fmt import table\n    return table\n')
    with open(pkg / 'core' / 'memo.py', 'a') as f:             # core -> sweep
        f.write('\n\ndef _planted():\n    from ..sweep.engine import map_cells\n    return map_cells\n')
    with open(pkg / 'control' / 'fl.py', 'a') as f:            # rclpy below the ROS floor
        f.write('\n\ndef _planted():\n    import rclpy\n    return rclpy\n')
    (pkg / 'newfloor').mkdir()
    (pkg / 'newfloor' / '__init__.py').write_text('')
    got = problems(pkg)
    assert any(p.startswith('import circle:') and 'admt_ros.analysis.fmt' in p and 'admt_ros.analysis.sperling' in p
               for p in got), got
    assert set(got[1:]) == {
        'upward import: admt_ros.core.memo (floor 0) imports admt_ros.sweep (floor 3)',          # its __init__ runs
        'upward import: admt_ros.core.memo (floor 0) imports admt_ros.sweep.engine (floor 3)',
        'admt_ros.control.fl (floor 1, below ros) imports rclpy',
        'import circle: admt_ros.analysis.fmt -> admt_ros.analysis.sperling'}, got
    assert got[0] == "admt_ros.newfloor: unit 'newfloor' is on no floor of docs/architecture.md", got


def _resolves(dotted: str) -> bool:
    """``core.sim.run`` -> admt_ros.core.sim has ``run`` (the longest importable module prefix,
    then attributes)."""
    import importlib
    parts = dotted.split('.')
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module('.'.join([PKG] + parts[:i]))
        except ImportError:
            continue
        for a in parts[i:]:
            if not hasattr(obj, a):
                return False
            obj = getattr(obj, a)
        return True
    return False


def test_the_modules_and_files_architecture_md_names_exist():
    """The page's data flow and 'where new code goes' name real modules, functions and files."""
    text = (ROOT / 'docs' / 'architecture.md').read_text()
    units = '|'.join(sorted(floors(), key=len, reverse=True))
    dotted = set(re.findall(rf'(?<![\w./])((?:{units})(?:\.[A-Za-z_]\w*)+)', text))
    dotted = {d for d in dotted if not d.endswith('.py')}
    files = {f for f in re.findall(r'`([\w./-]+\.py)`', text) if '<' not in f}
    assert len(dotted) > 10 and len(files) > 5, (dotted, files)          # the scan reads the page
    missing = sorted(d for d in dotted if not _resolves(d))
    missing += sorted(f for f in files if not any((base / f).is_file() for base in (ROOT, ROOT / PKG, ROOT / PKG / 'models')))
    assert not missing, f'docs/architecture.md names what does not exist: {missing}'

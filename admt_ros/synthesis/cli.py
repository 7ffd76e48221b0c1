"""``admt-ros synth fourbar``: four-bar function-generation synthesis (Freudenstein, Newton-HCM).

Examples::

    admt-ros synth fourbar                       # Table 1, 4 and 5 points, beside Tables 2-4
    admt-ros synth fourbar --points 3
    admt-ros synth fourbar --points 5 --multistart 128 --json out.json
    admt-ros synth fourbar --angles 100:38.5 123:61 141:77 158:90.5 --plant-config fb.yaml
    admt-ros synth fourbar --points 4 --scenario-out out/fb4.yaml && admt-ros run out/fb4.yaml
    admt-ros synth fourbar --points 4 --real      # the paper's real homotopy (fails: reported)
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from ..core.jsonout import json_default
from ..core.params import ParameterError
from . import freudenstein as fr
from . import hcm
from ..core.cliargs import int_range, positive

PLANT_NODE = 'fourbar_plant'
# parameter names of admt_ros/models/fourbar.py (FourBarPlant)
PLANT_LENGTHS = 'lengths'


def add_arguments(parser):
    sub = parser.add_subparsers(dest='mechanism', required=True, metavar='MECHANISM')
    p = sub.add_parser('fourbar', help='four-bar function generation (3, 4 or 5 precision points)',
                       description='Four-bar function-generation synthesis: Freudenstein equation, 3 points '
                                   'by Eq. 16, 4 and 5 points by Newton-HCM; prints the paper\'s Tables 2-4 '
                                   'beside ours.')
    p.add_argument('--points', type=int, choices=(3, 4, 5), action='append',
                   help='number of precision points (repeatable; default: 4 and 5 for Table 1, '
                        'all given pairs with --angles)')
    p.add_argument('--angles', nargs='+', metavar='PSI:PHI',
                   help='precision points as input:output angle pairs in degrees '
                        '(default: Table 1, 100:38.5 123:61 141:77 158:90.5 188:108)')
    p.add_argument('--multistart', type=int_range(0), default=0, metavar='N',
                   help='also run N random-start HCM paths and list every distinct real solution')
    p.add_argument('--seed', type=int, default=0, help='seed of the multi-start (default 0)')
    p.add_argument('--dt', type=float, default=1e-4, help='homotopy step (paper: 1e-4)')
    p.add_argument('--multistart-dt', type=positive(), default=1e-3, help='homotopy step of the multi-start paths')
    p.add_argument('--x0', type=float, nargs='+', help='initial guess (paper: 1 1 1 1 1)')
    p.add_argument('--aux', metavar='G1,G2,...',
                   help="auxiliary functions G_i, comma separated (write --aux=..., they start with '-'), "
                        "e.g. --aux='k1,-k2,-k3-1,cos(psi0)'; 'paper' = Table 2 exactly as printed (the 5-point "
                        "row is singular); default: Table 2 with G5 = -cos(phi0)")
    p.add_argument('--gamma-fan', type=int, default=hcm.DEFAULT_FAN, metavar='K',
                   help='number of complex gamma paths exp(i pi (j+1/2)/K) (default %(default)s)')
    p.add_argument('--real', action='store_true',
                   help="the paper's real homotopy H = t F + (1 - t) G (gamma = 1, one path)")
    p.add_argument('--tol', type=positive(), default=1e-10, help='|F| accepted at t = 1 (default 1e-10)')
    p.add_argument('--json', metavar='PATH', help='write the solutions as JSON')
    p.add_argument('--plots', metavar='DIR',
                   help='write synth_<n>pp.png per problem: the linkage at each precision point and the '
                        'structural error of every real solution (the paper\'s marked where it differs)')
    p.add_argument('--plant-config', metavar='PATH',
                   help='write a fourbar_plant ROS params YAML of the selected linkage (last problem)')
    p.add_argument('--scenario-out', metavar='PATH',
                   help='write a scenario YAML of the selected linkage (last problem) that `admt-ros run PATH` '
                        'runs: the plant alone, its crank sweeping the precision input range')
    p.add_argument('--ground-length', type=positive('m'), default=0.08,
                   help='ground link l1 in m for --plant-config / --scenario-out (default 0.08, the dynamics '
                        'paper\'s)')
    p.add_argument('--quiet', action='store_true', help='print only the one-line summaries')


# -- input --------------------------------------------------------------------------------
def parse_angles(tokens):
    if not tokens:
        return list(fr.PAPER_PSI_DEG), list(fr.PAPER_PHI_DEG)
    psi, phi = [], []
    for tok in tokens:
        parts = str(tok).replace(',', ':').split(':')
        try:
            if len(parts) != 2:
                raise ValueError
            a, b = float(parts[0]), float(parts[1])
        except ValueError:
            raise ParameterError('angles', f'expected PSI:PHI pairs in degrees, e.g. 100:38.5 (got {tok!r})') from None
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ParameterError('angles', f'angles must be finite numbers (got {tok!r})')
        psi.append(a)
        phi.append(b)
    return psi, phi


def check_points(psi_deg, phi_deg, n):
    if n > len(psi_deg):
        raise ParameterError('points', f'{n} points requested but only {len(psi_deg)} angle pairs given')
    psi = psi_deg[:n]
    for i in range(n):
        for j in range(i):
            if abs(((psi[i] - psi[j]) + 180.0) % 360.0 - 180.0) < 1e-9:
                raise ParameterError('angles', f'precision input angles must be distinct: psi_{i + 1} = '
                                     f'{psi[i]:g} deg repeats psi_{j + 1} = {psi[j]:g} deg (mod 360)')
    return np.radians(psi), np.radians(phi_deg[:n])


def problem_sizes(args, npairs, default_table):
    if args.points:
        return sorted(set(args.points))
    if default_table:
        return [4, 5]
    if npairs < 3 or npairs > 5:
        raise ParameterError('angles', f'function generation takes 3, 4 or 5 precision points (the problem has '
                             f'at most five unknowns); got {npairs} pairs')
    return [npairs]


# -- solving ------------------------------------------------------------------------------
def solve_problem(args, psi_deg, phi_deg, n):
    """Returns a dict: points, solutions (list of Solution, best first), summary, errors."""
    psi, phi = check_points(psi_deg, phi_deg, n)
    out = {'points': n, 'psi_deg': list(psi_deg[:n]), 'phi_deg': list(phi_deg[:n]), 'errors': [], 'summary': {}}
    if n == 3:
        out['solutions'] = [fr.solve_three(psi, phi)]
        out['method'] = 'linear system of Eq. 16'
        return out
    if args.x0 is not None and len(args.x0) < n:
        raise ParameterError('x0', f'needs {n} numbers for {n} points (got {len(args.x0)})')
    x0 = None if args.x0 is None else args.x0[:n]
    aux = None
    if args.aux is not None:
        if args.aux.strip().lower() == 'paper':
            aux = hcm.PAPER_AUX[n]
        else:
            aux = [a for a in args.aux.replace(';', ',').split(',') if a.strip()]
    gammas = [1.0] if args.real else hcm.fan(args.gamma_fan)
    sols = []
    out['method'] = ('Newton-HCM, real homotopy (gamma = 1)' if args.real
                     else f'Newton-HCM, {len(gammas)} complex gamma paths')
    try:
        r = hcm.solve_hcm(psi, phi, aux=aux, x0=x0, dt=args.dt, gammas=gammas, tol=args.tol)
        sols = list(r.solutions)
        out['summary']['hcm'] = r.summary
        out['aux'] = r.aux
    except fr.SynthesisError as exc:
        if not args.multistart:
            raise
        out['errors'].append(str(exc))
        out['summary']['hcm'] = {'error': str(exc), 'residual': exc.residual}
    if args.multistart:
        m = hcm.multistart(psi, phi, starts=args.multistart, seed=args.seed, dt=args.multistart_dt, tol=args.tol)
        out['summary']['multistart'] = m.summary
        keys = {s.canonical_key(): s for s in sols}
        for s in sols:
            s.info['found_by'] = ['newton-hcm']
        for s in m.solutions:
            k = s.canonical_key()
            if k in keys:
                keys[k].info['found_by'].append('multistart-hcm')
                keys[k].info['multistart_paths'] = s.info['paths']
            else:
                s.info['found_by'] = ['multistart-hcm']
                keys[k] = s
                sols.append(s)
        if not sols:
            raise fr.SynthesisError(f'{n}-point synthesis found no real solution: ' + '; '.join(out['errors'])
                                    + f'; multi-start: {m.summary}')
    out['solutions'] = sols
    return out


# -- printing -----------------------------------------------------------------------------
def _f(v, fmt='{:.6g}'):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '-'
    return fmt.format(v)


def comparison_table(prob) -> str:
    n = prob['points']
    best = prob['solutions'][0]
    paper = fr.paper_solution(n) if (n in (4, 5) and prob.get('table1')) else None
    rows = []
    if paper is not None:
        ours = best
        P = fr.PAPER_SOLUTIONS[n]
        rows.append(('quantity', 'paper (printed)', 'paper in our Eq.', 'ours'))
        rows.append(('k1', _f(P['k'][0]), '', _f(ours.k[0])))
        rows.append(('k2', _f(P['k'][1]), '', _f(ours.k[1])))
        rows.append(('k3', _f(P['k'][2]), '', _f(ours.k[2])))
        rows.append(('psi0 (rad)', _f(P['psi0_rad']), '', _f(ours.psi0)))
        rows.append(('psi0 (deg)', _f(P['psi0_deg']), _f(math.degrees(paper.psi0)), _f(math.degrees(ours.psi0))))
        if n == 5:
            rows.append(('phi0 (rad)', _f(P['phi0_rad']), '', _f(ours.phi0)))
            rows.append(('phi0 (deg)', _f(P['phi0_deg']), _f(math.degrees(paper.phi0)), _f(math.degrees(ours.phi0))))
        for i in range(4):
            rows.append((f'l{i + 1} (Eq. 14)', _f(P['lengths'][i]), _f(paper.lengths[i]), _f(ours.lengths[i])))
        for i in range(n):
            rows.append((f'residual {i + 1}', '', _f(paper.residuals[i], '{:.3e}'), _f(ours.residuals[i], '{:.3e}')))
        for i in range(n):
            rows.append((f'psi_{i + 1} (deg, Table 4)', '', _f(math.degrees(paper.psi_abs[i]) % 360, '{:.2f}'),
                         _f(math.degrees(ours.psi_abs[i]) % 360, '{:.2f}')))
        for i in range(n):
            rows.append((f'phi_{i + 1} (deg, Table 4)', '', _f(math.degrees(paper.phi_abs[i]) % 360, '{:.2f}'),
                         _f(math.degrees(ours.phi_abs[i]) % 360, '{:.2f}')))
        rows.append(('traced phi error max (deg)', '', _f(paper.defect.max_trace_error_deg, '{:.3g}'),
                     _f(ours.defect.max_trace_error_deg, '{:.3g}')))
        rows.append(('Grashof', '', paper.grashof, ours.grashof))
        rows.append(('defect-free', '', str(paper.defect_free), str(ours.defect_free)))
    else:
        s = best
        rows.append(('quantity', 'ours', '', ''))
        for name, v in (('k1', s.k[0]), ('k2', s.k[1]), ('k3', s.k[2]), ('psi0 (deg)', math.degrees(s.psi0)),
                        ('phi0 (deg)', math.degrees(s.phi0))):
            rows.append((name, _f(v), '', ''))
        for i in range(4):
            rows.append((f'l{i + 1} (Eq. 14)', _f(s.lengths[i]), '', ''))
        for i in range(n):
            rows.append((f'residual {i + 1}', _f(s.residuals[i], '{:.3e}'), '', ''))
        rows.append(('Grashof', s.grashof, '', ''))
        rows.append(('defect-free', str(s.defect_free), '', ''))
    w = [max(len(r[c]) for r in rows) for c in range(4)]
    lines = ['  ' + '  '.join(r[c].ljust(w[c]) for c in range(4)).rstrip() for r in rows]
    lines.insert(1, '  ' + '  '.join('-' * w[c] for c in range(4)).rstrip())
    return '\n'.join(lines)


def solutions_table(prob) -> str:
    head = ('#', 'k1', 'k2', 'k3', 'psi0 deg', 'phi0 deg', 'l2', 'l3', 'l4', 'max|res|', 'Grashof', 'defect-free', 'found by')
    rows = [head]
    for i, s in enumerate(prob['solutions']):
        rows.append((str(i + 1), _f(s.k[0]), _f(s.k[1]), _f(s.k[2]), _f(math.degrees(s.psi0), '{:.4f}'),
                     _f(math.degrees(s.phi0), '{:.4f}'), _f(s.lengths[1]), _f(s.lengths[2]), _f(s.lengths[3]),
                     _f(s.max_residual, '{:.1e}'), s.grashof, str(s.defect_free),
                     ','.join(s.info.get('found_by', [s.method])) + (f" ({s.info['paths']} paths)" if 'paths' in s.info else '')))
    w = [max(len(r[c]) for r in rows) for c in range(len(head))]
    return '\n'.join('  ' + '  '.join(r[c].ljust(w[c]) for c in range(len(head))).rstrip() for r in rows)


# -- outputs ------------------------------------------------------------------------------
def plant_params(sol: fr.Solution, ground_length: float = 0.08) -> dict:
    """fourbar_plant parameters driving the synthesised linkage through its precision range."""
    if sol.physical is None:
        raise fr.SynthesisError('the selected solution has l3^2 < 0: no real linkage to write')
    lens, p0, f0 = sol.physical
    if not (ground_length > 0 and math.isfinite(ground_length)):
        raise ParameterError('ground_length', f'must be a number > 0 (got {ground_length})')
    scale = ground_length / lens[0]
    psi = sol.dpsi + p0                      # physical input angles, unwrapped increments
    lo, hi = float(np.min(psi)), float(np.max(psi))
    sigma = int(sol.defect.branch_signs[0]) if sol.defect.branch_signs else 1
    return {
        'configuration': 'ideal',
        PLANT_LENGTHS: [float(v * scale) for v in lens],
        'branch': sigma if sigma in (1, -1) else 1,
        'theta0': float(fr.wrap_2pi((lo + hi) / 2.0)),
        'amplitude_deg': float(math.degrees((hi - lo) / 2.0)),
    }


def _describe(sol: fr.Solution) -> str:
    return (f'{sol.points}-point function generator (admt-ros synth fourbar): k = [{sol.k[0]:.6g}, {sol.k[1]:.6g}, '
            f'{sol.k[2]:.6g}], psi0 = {math.degrees(sol.psi0):.4f} deg, phi0 = {math.degrees(sol.phi0):.4f} deg; '
            'ideal joints, crank by Eq. 19 over the precision input range, no controller')


def write_scenario(path, sol: fr.Solution, ground_length: float = 0.08, name: str | None = None):
    """A scenario ``admt-ros run`` accepts: the synthesised linkage alone (the crank is prescribed),
    one crank period at 1 ms, recording every topic when ``--record`` is given."""
    import yaml

    from ..core import scenario as scn
    from ..models.fourbar import FourBarPlant
    params = plant_params(sol, ground_length)
    plant = FourBarPlant(**params)                        # refuses a linkage that cannot run
    period = 2.0 * math.pi / plant.omega
    name = name or Path(path).stem
    doc = {'scenario': name, 'description': _describe(sol), 'namespace': '/fourbar',
           'plant': {'kind': 'fourbar', 'params': params},
           'time': {'mode': 'lockstep', 'dt': 0.001, 'duration': round(period, 6)}, 'record': {'topics': []}}
    text = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
    scn.parse(yaml.safe_load(text), str(path))            # the file we write is one `admt-ros run` accepts
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(f'# {_describe(sol)}\n# Run it: admt-ros run {path}\n' + text)
    return doc


def write_plant_config(path, sol: fr.Solution, ground_length: float = 0.08):
    import yaml
    params = plant_params(sol, ground_length)   # drive: profile (the default): the plant runs alone
    lens, p0, f0 = sol.physical
    header = [
        f'# Four-bar plant of a synthesised function generator (admt-ros synth fourbar, {sol.points} points).',
        f'# Freudenstein k = [{sol.k[0]:.10g}, {sol.k[1]:.10g}, {sol.k[2]:.10g}], psi0 = {math.degrees(sol.psi0):.6f} deg, '
        f'phi0 = {math.degrees(sol.phi0):.6f} deg, max |residual| = {sol.max_residual:.2e}.',
        f'# Physical linkage (positive lengths, l1 = 1): {[round(v, 8) for v in lens]}, input angles psi_i + '
        f'{math.degrees(p0):.6f} deg, output angles phi_i + {math.degrees(f0):.6f} deg; scaled to l1 = {ground_length:g} m.',
        f'# {sol.grashof}; defect-free: {sol.defect_free} ({sol.defect.reason}).',
        '# The crank sweeps the precision input range: theta2 = Theta cos(w t) + theta02 (Eq. 19 of the dynamics paper).',
        '# lengths = [l1 ground, l2 crank, l3 coupler, l4 rocker] (admt_ros/models/fourbar.py); other parameters keep '
        'their defaults.',
        f'# Run the plant alone: fourbar_plant --ros-args --params-file {path} -p duration:=1.0',
    ]
    body = yaml.safe_dump({f'/**/{PLANT_NODE}': {'ros__parameters': params}}, sort_keys=False, default_flow_style=None)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text('\n'.join(header) + '\n' + body)
    return params


def run(args) -> int:
    if getattr(args, 'mechanism', None) != 'fourbar':
        raise ParameterError('mechanism', f"unknown mechanism {getattr(args, 'mechanism', None)!r}; allowed: 'fourbar'")
    if not (0 < args.dt <= 0.5):
        raise ParameterError('dt', f'must be a number > 0 and <= 0.5 (got {args.dt})')
    if args.multistart < 0:
        raise ParameterError('multistart', f'must be an integer >= 0 (got {args.multistart})')
    psi_deg, phi_deg = parse_angles(args.angles)
    default_table = not args.angles
    sizes = problem_sizes(args, len(psi_deg), default_table)
    problems = []
    for n in sizes:
        try:
            prob = solve_problem(args, psi_deg, phi_deg, n)
        except fr.SynthesisError as exc:
            print(f'admt-ros synth: error: {exc}', file=sys.stderr)
            return 1
        prob['table1'] = default_table or (list(psi_deg[:n]) == list(fr.PAPER_PSI_DEG[:n])
                                           and list(phi_deg[:n]) == list(fr.PAPER_PHI_DEG[:n]))
        problems.append(prob)
        best = prob['solutions'][0]
        src = 'Table 1' if prob['table1'] else 'given angles'
        print(f"{n} precision points ({src}), {prob['method']}: {len(prob['solutions'])} distinct real "
              f"linkage(s); selected k = [{best.k[0]:.6f}, {best.k[1]:.6f}, {best.k[2]:.6f}], "
              f"psi0 = {math.degrees(best.psi0):.4f} deg, phi0 = {math.degrees(best.phi0):.4f} deg, "
              f"max |residual| = {best.max_residual:.1e}, {best.grashof}, defect-free: {best.defect_free}")
        if not args.quiet:
            for e in prob['errors']:
                print(f'  note: {e}')
            if prob['summary']:
                print(f"  paths: {json.dumps(prob['summary'])}")
            print(comparison_table(prob))
            if len(prob['solutions']) > 1 or args.multistart:
                print('  all distinct real solutions (selected first):')
                print(solutions_table(prob))
            print()
    if args.json:
        doc = {'command': 'admt-ros synth fourbar', 'solutions': [], 'problems': []}
        for prob in problems:
            for i, s in enumerate(prob['solutions']):
                d = s.to_dict()
                d['selected'] = i == 0
                doc['solutions'].append(d)
            entry = {k: prob[k] for k in ('points', 'psi_deg', 'phi_deg', 'method', 'summary', 'errors', 'table1')}
            if prob['table1'] and prob['points'] in (4, 5):
                entry['paper'] = fr.paper_solution(prob['points']).to_dict()
            problems_json = entry
            doc['problems'].append(problems_json)
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(doc, indent=2, default=json_default))
        print(f'wrote {args.json}')
    if args.plots:
        from .plots import write as write_plots
        for f in write_plots(problems, args.plots):
            print(f'wrote {f}')
    if args.plant_config:
        sol = problems[-1]['solutions'][0]
        try:
            write_plant_config(args.plant_config, sol, args.ground_length)
        except fr.SynthesisError as exc:
            print(f'admt-ros synth: error: {exc}', file=sys.stderr)
            return 1
        print(f"wrote {args.plant_config} ({problems[-1]['points']}-point linkage)")
    if args.scenario_out:
        sol = problems[-1]['solutions'][0]
        try:
            write_scenario(args.scenario_out, sol, args.ground_length)
        except fr.SynthesisError as exc:
            print(f'admt-ros synth: error: {exc}', file=sys.stderr)
            return 1
        print(f"wrote {args.scenario_out} ({problems[-1]['points']}-point linkage; run it with "
              f"`admt-ros run {args.scenario_out}`)")
    return 0

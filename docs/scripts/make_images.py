"""Regenerate the small PNGs under docs/img/ that the README shows.

    .venv/bin/python docs/scripts/make_images.py [--only NAME ...] [--keep DIR]

Each image is a figure the package's own commands write (the command is listed in IMAGES and
in docs/figures.md), run here into a scratch directory and shrunk to a width of WIDTH pixels
with an adaptive 128-colour palette (tens of KB each). Takes about ten minutes on 2 cores: it
runs the full continuum, 3PRR, four-bar and train reproductions (the figures beside the README's
tables come from the same runs as the tables, not from --quick ones).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
IMG = ROOT / 'docs' / 'img'
WIDTH = 640
ADMT = [str(Path(sys.executable).parent / 'admt-ros')]

# image name -> (command writing into {d}, file it writes under {d})
IMAGES = {
    'continuum_circle.png': (['reproduce', 'continuum', '--plots', '{d}/continuum', '--no-progress'],
                             'continuum/continuum_circle_ee_path.png'),
    'prr3_tracking.png': (['reproduce', 'prr3', '--plots', '{d}/prr3', '--no-progress'],
                          'prr3/prr3_fig5_fuzzy_load.png'),
    'fuzzy_sets.png': (['reproduce', 'prr3', '--plots', '{d}/prr3', '--no-progress'],
                       'prr3/prr3_fig4_fuzzy_sets.png'),
    'fourbar_poincare.png': (['reproduce', 'fourbar', '--plots', '{d}/fourbar', '--no-progress'],
                             'fourbar/fig20_poincare_sections.png'),
    'fourbar_drawing.png': (['draw', 'fourbar_clearance', '--times', '0', '0.2', '0.4', '--png', '{d}/fourbar_drawing.png'],
                            'fourbar_drawing.png'),
    'synth_fourbar.png': (['synth', 'fourbar', '--plots', '{d}/synth'], 'synth/synth_4pp.png'),
    'train_fig7.png': (['reproduce', 'train', '--plots', '{d}/train', '--no-progress'],
                       'train/train_fig7_comparison.png'),
    'train_drawing.png': (['draw', 'train_passenger', '--times', '2', '--png', '{d}/train_drawing.png'],
                          'train_drawing.png'),
}


def shrink(src: Path, dst: Path, width: int = WIDTH) -> int:
    from PIL import Image
    im = Image.open(src).convert('RGB')
    if im.width > width:
        im = im.resize((width, round(im.height * width / im.width)), Image.LANCZOS)
    im.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(dst, optimize=True)
    return dst.stat().st_size


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--only', nargs='+', choices=sorted(IMAGES), help='only these images')
    ap.add_argument('--keep', metavar='DIR', help='scratch directory to keep (default: a temporary one)')
    args = ap.parse_args(argv)
    names = args.only or list(IMAGES)
    scratch = Path(args.keep or tempfile.mkdtemp(prefix='admt_img_'))
    scratch.mkdir(parents=True, exist_ok=True)
    IMG.mkdir(parents=True, exist_ok=True)
    done, rc = set(), 0
    for name in names:
        cmd, out = IMAGES[name]
        argv_ = [a.format(d=scratch) for a in cmd]
        if tuple(argv_) not in done:
            print('admt-ros ' + ' '.join(cmd), flush=True)
            r = subprocess.run(ADMT + argv_, cwd=ROOT, stdout=subprocess.DEVNULL)
            done.add(tuple(argv_))
            if r.returncode not in (0, 1):     # synth/reproduce exit 1 on a reported paper mismatch
                print(f'  failed (exit {r.returncode})', file=sys.stderr)
        src = scratch / out
        if not src.exists():
            print(f'  {name}: {out} was not written', file=sys.stderr)
            rc = 1
            continue
        size = shrink(src, IMG / name)
        print(f'  docs/img/{name}: {size / 1024:.0f} KB')
    if not args.keep:
        shutil.rmtree(scratch, ignore_errors=True)
    return rc


if __name__ == '__main__':
    sys.exit(main())

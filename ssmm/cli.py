"""The ``ssmm`` command line.  Every command takes ``--model FILE``."""
from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

from derive.errors import InputError
from derive.model import DEFAULT_MODEL, GENERATED, generated_dir, load_model

from .backends import BackendError
from .bag.cli import add_parser as add_bag
from .cache import add_parser as add_cache, cache_dir
from .data.cli import add_parser as add_data, cmd_identify as cmd_identify_one, identify_settings
from .fleet.cli import add_identify_options, add_parser as add_sweep, cmd_identify_many, many_logs
from .data.errors import ApplyError
from .mpc.cli import add_parser as add_mpc
from .errors import UsageError
from .sim.errors import SimulationDiverged
from .sim.cli import add_parser as add_simulate, demo as simulation_demo
from . import interrupt, transaction
from .interrupt import Terminated
from .transaction import write_atomic
from .view.cli import add_parser as add_view


def _model(args):
    return load_model(args.model)


def cmd_urdf(args) -> int:
    from derive.urdf import to_urdf  # lazy: loaded when the command runs
    text = to_urdf(_model(args), mesh_base=Path(args.out).parent if args.out else None)
    if args.out:
        write_atomic(Path(args.out), text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_mjcf(args) -> int:
    from derive.mjcf import to_mjcf  # lazy: loaded when the command runs
    model = _model(args)
    text = to_mjcf(model)              # a model MJCF cannot express raises before anything is written
    write_atomic(Path(args.out), text)
    print(f"{args.out}: MJCF of {model.name} (MuJoCo; contact mapping in derive/mjcf.py)")
    return 0


def cmd_import_urdf(args) -> int:
    """URDF (+ overlay) -> a model file, validated by loading it before it is written."""
    import tempfile  # lazy: loaded when the command runs

    from derive.urdf_import import to_model_toml  # lazy: loaded when the command runs
    text = to_model_toml(Path(args.urdf), Path(args.overlay) if args.overlay else None)
    out = Path(args.out)
    with tempfile.TemporaryDirectory() as d:          # the text must load as a model: else nothing is written
        probe = Path(d) / out.name
        probe.write_text(text)
        model = load_model(probe)
    write_atomic(out, text)
    print(f"{out}: model {model.name} from {args.urdf}: {model.nv} DOF, {len(model.bodies)} bodies, "
          f"{len(model.frames)} frames; wheels left {', '.join(model.drive.left) or '-'}, "
          f"right {', '.join(model.drive.right) or '-'}; manipulator {', '.join(model.drive.manipulator) or '-'}")
    return 0


def cmd_regenerate(args) -> int:
    from .io import regenerate  # lazy: loaded when the command runs
    model = _model(args)
    out = Path(args.out) if args.out else generated_dir(model)
    changed, written = regenerate(model, out, force=args.force)
    if not changed:
        print(f"{out}: up to date for {model.name} (the current sources produce this set)")
    else:
        print(f"{out}: regenerated {model.name}: {len(written)} file(s) changed"
              + "".join(f"\n  {w}" for w in written))
    return 0


def cmd_check(args) -> int:
    from derive.emit.pipeline import check  # lazy: loaded when the command runs

    from .io import fresh, store_dir  # lazy: loaded when the command runs
    model = _model(args)
    out = Path(args.out) if args.out else generated_dir(model)
    if not args.deep and fresh(out, model):       # its manifest records the current sources' key
        print(f"{'generated/' if out == GENERATED else out} is what the current sources produce "
              f"for {model.name} (keys match; --deep re-derives)")
        return 0
    diff = check(model, out, store=None if args.deep else store_dir())
    if diff:
        sys.stdout.write(diff)
        fix = ("make regenerate" if out == GENERATED else
               f"ssmm regenerate --model {args.model}" + (f" --out {args.out}" if args.out else ""))
        print(f"ssmm: error: {out} differs from a fresh regeneration of {model.name} "
              f"(run `{fix}` and commit)", file=sys.stderr)
        return 1
    from derive.emit.render import manifest_content  # lazy: loaded when the command runs

    from .io import remember  # lazy: loaded when the command runs
    content = manifest_content(out, model)
    if content:                       # the set is what these sources produce: later runs know it
        remember(model, content)
    print(f"{'generated/' if out == GENERATED else out} matches a fresh regeneration of {model.name}")
    return 0


def cmd_demo(args) -> int:
    """The main job: derive + emit (regenerate), a short simulation, the NMPC's
    default task in closed loop, then the paper check table."""
    from .io import regenerate  # lazy: loaded when the command runs
    model = _model(args)
    t0 = time.perf_counter()
    changed, written = regenerate(model, generated_dir(model))
    state = f"{len(written)} file(s) written" if changed else "up to date"
    print(f"derived and emitted {model.name}: {model.nv} DOF, {len(model.bodies)} bodies, "
          f"{sum(len(b.contact_points) for b in model.bodies)} contact points; generated/ {state} "
          f"({time.perf_counter() - t0:.1f} s)")
    simulation_demo(out_dir=Path("out") / "demo", model_path=args.model)        # a few seconds of the straight scenario
    from .mpc.run import demo as mpc_demo  # lazy: the NMPC (CasADi, SciPy) only for the demo
    mpc_demo(out_dir=Path("out") / "demo" / "mpc", model_path=args.model)      # the default NMPC task in closed loop
    if generated_dir(model) == GENERATED:             # the paper's machine: its closed forms
        _paper_table(model)
    return 0


def cmd_identify(args) -> int:
    """``ssmm identify``: one log (ssmm/data/cli.py), or several logs or a folder on Dask
    (ssmm/fleet/cli.py); a bag is one log, though a folder."""
    from .bag.read import is_bag  # lazy: loaded when the command runs
    if many_logs(args) and not (len(args.log) == 1 and is_bag(args.log[0])):
        return cmd_identify_many(args, identify_settings(args))
    args.log = args.log[0]
    return cmd_identify_one(args)


def _paper_table(model) -> None:
    """The paper check's verdicts: read from generated/ when its reports are current, else run."""
    from derive.paper import print_table  # lazy: loaded when the command runs
    from derive.paper.product import is_current  # lazy: loaded when the command runs
    print_table(GENERATED, saved_is_fresh=is_current(GENERATED))


def cmd_check_paper(args) -> int:
    """The check against the paper's closed forms (uses models/paper_closed_forms.toml): its
    reports in generated/ written when their key is not the current sources' (--check: run it
    and fail with a diff when generated/ differs, writing nothing)."""
    from derive.emit.pipeline import diff_files  # lazy: loaded when the command runs
    from derive.paper.product import is_current, product_files  # lazy: loaded when the command runs

    from .transaction import Transaction  # lazy: loaded when the command runs
    if args.check:
        diff = diff_files(product_files(), GENERATED)
        if diff:
            sys.stdout.write(diff)
            print("ssmm: error: generated/paper_check.* differ from a fresh run of the paper check "
                  "(run `ssmm check-paper` and commit)", file=sys.stderr)
            return 1
        print("generated/paper_check.* match a fresh run of the paper check")
    elif not is_current(GENERATED):
        tx = Transaction(GENERATED)
        for rel, text in product_files().items():
            tx.stage(GENERATED / rel, text)
        written = tx.commit()
        print(f"generated/: paper check run, {len(written)} file(s) changed")
    _paper_table(load_model())
    return 0


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error naming the option and pointing to --help (no usage
    block); the subcommands' parsers are of this class too."""

    def error(self, message):
        self.exit(2, f"ssmm: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="ssmm", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    def add(name, func, help_):
        sp_ = sub.add_parser(name, help=help_)
        sp_.add_argument("--model", default=str(DEFAULT_MODEL),
                         help="model file (default: the built-in CAT 262C)")
        sp_.set_defaults(func=func)
        return sp_

    add("demo", cmd_demo, "the main job: derive, emit, simulate, NMPC, check against the paper")
    r = add("regenerate", cmd_regenerate, "derive the model and write generated/")
    r.add_argument("--out", help="output folder (default: generated/ for the built-in model, "
                   "generated/<name>/ beside any other model file)")
    r.add_argument("--force", action="store_true", help="regenerate even if the inputs are unchanged")
    c = add("check", cmd_check, "fail with a diff if generated/ differs from a fresh regeneration")
    c.add_argument("--out", help="folder to compare (default: as regenerate's)")
    c.add_argument("--deep", action="store_true", help="re-derive every function even when the keys match")
    u = add("urdf", cmd_urdf, "write the model as URDF")
    u.add_argument("--out", help="output file (default: stdout)")
    j = add("mjcf", cmd_mjcf, "write the model as MJCF (MuJoCo)")
    j.add_argument("--out", required=True, help="output file (.xml)")
    i = sub.add_parser("import-urdf", help="write a model file from a URDF and an overlay (derive/urdf_import.py)")
    i.add_argument("urdf", help="the robot's URDF")
    i.add_argument("--overlay", help="TOML: the base link, wheels and sides, contact, attached URDFs")
    i.add_argument("--out", required=True, help="the model file to write (.toml)")
    i.set_defaults(func=cmd_import_urdf)
    add_simulate(sub, add)
    add_mpc(sub, add)
    identify = add_data(sub, add)       # residual, identify
    add_identify_options(identify)      # several logs: the fleet (ssmm/fleet/cli.py)
    identify.set_defaults(func=cmd_identify)
    add_sweep(sub, add)      # ssmm sweep (Dask)
    add_bag(sub, add)        # bag export, bag import
    add_view(sub, add)
    add_cache(sub, add)
    cp = add("check-paper", cmd_check_paper, "run (when its inputs changed) and print the check of the paper's "
             "closed forms (independent of --model: uses models/paper_closed_forms.toml)")
    cp.add_argument("--check", action="store_true", help="run it and fail with a diff when generated/ differs")
    return p


def _interrupted(exc: BaseException, code: int, name: str) -> int:
    note = getattr(exc, "ssmm_note", None) or "no file half-written"
    print(f"ssmm: interrupted ({name}); {note}", file=sys.stderr)
    return code


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    old = interrupt.install()
    try:
        code = _dispatch(args)
    except KeyboardInterrupt as exc:
        return _interrupted(exc, 130, "SIGINT")
    except Terminated as exc:
        return _interrupted(exc, 143, "SIGTERM")
    except Exception as exc:
        if not interrupt.RECEIVED:
            raise
        return _after_signal(exc)
    finally:
        interrupt.restore(old)
        transaction.INPUTS.clear()        # protected for this command only (main may run again in-process)
    if interrupt.RECEIVED and code not in (0, 130, 143):
        return _after_signal(None)        # the signal ended the work in an error: it is still an interrupt
    return code


def _after_signal(exc: BaseException | None) -> int:
    """A signal raised inside a C extension's callback comes back wrapped (CasADi's DM.__array__:
    SystemError "returned a result with an exception set"), or ends the work in an error message:
    either way the command was interrupted."""
    name = interrupt.RECEIVED[-1]
    return _interrupted(exc, 130 if name == "SIGINT" else 143, name)


# output options that name a file (all other --out / --report / --plot name folders)
FILE_OUTPUTS = {("urdf", "out"), ("import-urdf", "out"), ("simulate", "out"), ("mjcf", "out"), ("bag import", "out"), ("view", "out")}


# output folders replaced as a whole (not file by file)
REPLACED_FOLDERS = {("bag export", "out")}


# the arguments that name input files or folders (a log, a bag, a model, a map, ...)
INPUTS = ("log", "logs", "bag", "urdf", "model", "map", "overlay", "scenario", "task")


def _inputs(args) -> list[tuple[str, Path]]:
    out = []
    for name in INPUTS:
        value = getattr(args, name, None)
        for v in (value if isinstance(value, list) else [value]):
            if isinstance(v, str) and v and Path(v).exists():
                out.append((name, Path(v).resolve()))
    return out


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a == b or os.path.samefile(a, b)
    except OSError:
        return False


def _refuse_output_over_input(args, opt: str, value: str) -> None:
    """An output that is an input, or lies inside an input folder (a bag), is refused."""
    out = Path(value).resolve()
    for name, src in _inputs(args):
        if _same_file(out, src) if out.exists() else out == src:
            raise UsageError(f"--{opt}: {value}: is the {name} this command reads; choose another name")
        if src.is_dir() and src in out.parents:
            raise UsageError(f"--{opt}: {value}: inside the {name} folder {src} this command reads; "
                             "choose a path outside it")
        if (args.command, opt) in REPLACED_FOLDERS and out in src.parents:
            raise UsageError(f"--{opt}: {value}: holds the {name} {src} this command reads, and the "
                             "folder is replaced as a whole; choose another folder")


def check_outputs(args):
    """Every output path the user named, before any work: a file option must not name a
    folder, a folder option not a file, the first existing ancestor must be a writable
    folder, and no output may be (or lie inside) an input.  UsageError names the option
    and the path as given."""
    for opt in ("out", "report", "plot"):
        value = getattr(args, opt, None)
        if not value or not isinstance(value, str):
            continue
        _refuse_output_over_input(args, opt, value)
        p = Path(value)
        is_file = (args.command, opt) in FILE_OUTPUTS
        if is_file and p.is_dir():
            raise UsageError(f"--{opt}: {value}: is a folder, expected a file name")
        if not is_file and p.exists() and not p.is_dir():
            raise UsageError(f"--{opt}: {value}: exists and is not a folder")
        anc = p.parent if is_file else p
        while not anc.exists() and anc != anc.parent:
            anc = anc.parent
        if not anc.is_dir():
            raise UsageError(f"--{opt}: {value}: {anc} is not a folder")
        if not os.access(anc, os.W_OK | os.X_OK):
            raise UsageError(f"--{opt}: {value}: {anc} is not writable")


def clean_message(msg: str) -> str:
    """One line, numbers as numbers (nan, not np.float64(nan)), no cache paths."""
    msg = re.sub(r"np\.(?:float|int)\d*\(([^()]*)\)", r"\1", str(msg))
    try:
        root = str(cache_dir())
    except InputError:                # the cache setting itself is the problem: nothing to shorten
        return " ".join(msg.split()) if "\n" in msg else msg
    msg = re.sub(re.escape(root) + r"/\S*?([^/\s]+?)(?=[\s:,;)]|$)", r"(cached \1)", msg)
    return " ".join(msg.split()) if "\n" in msg else msg


def _os_error(exc: OSError) -> str:
    name = exc.filename
    if exc.filename2 is not None and (name is None or os.path.basename(str(name)).startswith(".")):
        name = exc.filename2                  # a temporary file's rename: name the target
    what = exc.strerror or exc.__class__.__name__
    return f"{name}: {what}" if name is not None else what


def protect_inputs(args) -> None:
    """Every input file (and a log's metadata sidecar) protected against any write of this
    command, whatever the name it is written by (ssmm/transaction.py ``protect``); the
    model file is written by ``identify --apply``, its job."""
    transaction.INPUTS.clear()
    for name, src in _inputs(args):
        if name == "model" and getattr(args, "apply", False):
            continue
        if src.is_file():
            transaction.protect(src, name)
            if name in ("log", "logs"):
                from .data.log_sidecar import sidecar_path  # lazy: only for a log
                side = sidecar_path(src)
                if side is not None:
                    transaction.protect(side, f"sidecar of the {name} {src.name}")


def _dispatch(args) -> int:
    try:
        check_outputs(args)
        protect_inputs(args)
        return args.func(args)
    except InputError as exc:         # model, scenario, task, log, bag, option: one line
        print(f"ssmm: error: {clean_message(exc)}", file=sys.stderr)
        return 2
    except (SimulationDiverged, ApplyError) as exc:
        print(f"ssmm: error: {clean_message(exc)}", file=sys.stderr)
        return 1
    except BrokenPipeError:           # `ssmm ... | head`: the reader left; no message (as cat does)
        try:                          # the interpreter's final flush must not fail again
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):
            pass
        return 141
    except OSError as exc:            # unreadable input, unwritable output, a full disk
        print(f"ssmm: error: {clean_message(_os_error(exc))}", file=sys.stderr)
        return 2
    except BackendError as exc:       # a compiler failure, a missing generated file: not the input
        print(f"ssmm: error: backend failed: {clean_message(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())

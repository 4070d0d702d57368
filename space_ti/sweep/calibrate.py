"""Calibration of the plausible box with Optuna: one parameter set shared by every method, fitted on the
training half of the presets' maps and scored on the test half. The target is the paper's Table I (`table1`:
the mean squared log-ratio of its cells) or its seven claims (`claims`: the mean squared miss of each claim's
deciding number, `space_ti.sweep.claims.claims_miss`), a search for a point where the claims hold together, or
where some of them do (`claims=("7",)`: can claim 7 hold anywhere in the box?).

The study lives in SQLite (`study.sqlite`) and its runs in a sweep database (`runs.sqlite`), both in the
output folder, so a killed calibration resumes: stored trials stay, a trial killed while running is marked
failed and its parameters are asked again (its stored runs are not rerun), and the sampler is seeded with
the seed plus the number of trials so far, so a resumed study is a function of its history. Trial 0 is
the defaults (clipped into the box), so the study says whether the defaults do better. Each trial's runs
go to the sweep's workers.
"""

from __future__ import annotations

import json
import math
import subprocess
from dataclasses import dataclass
from pathlib import Path

from space_ti.config import SimConfig
from space_ti.errors import SpaceError
from space_ti.io import atomic_path
from space_ti.sweep.bounds import Bound
from space_ti.sweep.claims import ClaimsMiss, check_claims, claims_miss
from space_ti.sweep.db import Store
from space_ti.sweep.points import Planner, rows_of, run_points
from space_ti.sweep.report import build
from space_ti.sweep.table1 import RATE_FLOOR, Cell, Loss, loss

STUDY = "space-ti-calibration"
TARGETS = ("table1", "claims")


def _optuna():
    try:
        import optuna
    except ImportError:
        raise SpaceError("calibrate needs Optuna: pip install 'space-ti[calib]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def defaults_in(box: list[Bound]) -> dict[str, float]:
    """The default of every parameter of the box, clipped into it."""
    return {b.name: min(max(float(getattr(SimConfig, b.name)), b.lo), b.hi) for b in box}


def start_point(path: str | Path, box: list[Bound]) -> dict[str, float]:
    """The box's parameters of a --config file, to be asked as a trial of its own: a point an earlier screen
    found near the target, so the sampler starts from it. A value outside the box is an error."""
    from space_ti.config import load_config

    config = load_config(path)
    point = {}
    for b in box:
        v = float(getattr(config, b.name))
        if not b.lo <= v <= b.hi:
            raise SpaceError(f"{path}: {b.name} = {v:g} is outside the box ({b.lo:g} to {b.hi:g})")
        point[b.name] = v
    return point


def suggest(trial, box: list[Bound]) -> dict[str, float]:
    return {b.name: float(trial.suggest_int(b.name, int(b.lo), int(b.hi)) if b.whole
                          else trial.suggest_float(b.name, b.lo, b.hi)) for b in box}


@dataclass
class Evaluation:
    params: dict[str, float]
    loss: Loss | None      # Table I's; None when a run failed or a cell is undefined (`error`)
    runs: int
    failed: int
    seconds: float
    error: str | None = None
    claims: ClaimsMiss | None = None   # None when a run failed

    def value(self, target: str) -> float | None:
        if target == "claims":
            return None if self.claims is None else self.claims.value
        return None if self.loss is None else self.loss.value

    def text(self, target: str) -> str:
        """The target's value first (what the trial is scored by), then the other target's."""
        table = ("undefined" if self.loss is None else
                 f"{self.loss.value:.4f} (RMS log-ratio {self.loss.rms:.3f}, {len(self.loss.terms)} cells)")
        if self.claims is None:
            return table
        holding = f"holding: {', '.join(self.claims.holding) or 'none'}"
        if target == "claims":
            return (f"{self.claims.value:.4f} ({self.claims.name}, RMS {self.claims.rms:.3f}), {holding}; "
                    f"Table I loss {table}")
        return f"{table}; {self.claims.name} {self.claims.value:.4f} (RMS {self.claims.rms:.3f}), {holding}"


class Calibration:
    def __init__(self, out_dir: Path, box: list[Bound], paper: list[Cell], train: Planner, test: Planner, *,
                 seed: int, workers: int, target: str = "table1", start: list[dict[str, float]] = (),
                 claims: tuple[str, ...] | None = None, executor: str = "local", scheduler: str | None = None,
                 quiet: bool = False, log=print):
        if target not in TARGETS:
            raise SpaceError(f"unknown calibration target {target!r} (choose from {', '.join(TARGETS)})")
        self.optuna = _optuna()
        self.out_dir, self.box, self.paper, self.train, self.test = out_dir, box, paper, train, test
        self.seed, self.target, self.start, self.log = seed, target, list(start), log
        self.claims = claims   # --target claims: the claims the claims miss is taken over; None: all seven
        self.run_args = dict(workers=workers, executor=executor, scheduler=scheduler, quiet=quiet)
        self.db = out_dir / "runs.sqlite"
        self.setup = {"box": [[b.name, b.lo, b.hi] for b in box], "train": train.sample.describe(),
                      "test": test.sample.describe(), "seed": seed, "rate_floor": RATE_FLOOR, "target": target,
                      "start": self.start}
        if claims is not None:   # absent for all seven, so a study of all seven made before the list resumes
            self.setup["claims"] = list(claims)
        self.study = self._open()

    # -------------------------------------------------------------------------------------------- study
    def _open(self):
        optuna = self.optuna
        storage = optuna.storages.RDBStorage(f"sqlite:///{self.out_dir / 'study.sqlite'}")
        try:
            history = len(optuna.load_study(study_name=STUDY, storage=storage).trials)
        except KeyError:  # a new study
            history = 0
        study = optuna.create_study(study_name=STUDY, storage=storage, direction="minimize", load_if_exists=True,
                                    sampler=optuna.samplers.TPESampler(seed=self.seed + history))
        stored = study.user_attrs.get("setup")
        if stored is None:
            study.set_user_attr("setup", json.loads(json.dumps(self.setup)))
            study.enqueue_trial(defaults_in(self.box), user_attrs={"defaults": True})
            for point in self.start:
                study.enqueue_trial(point, user_attrs={"start": True})
        elif stored != json.loads(json.dumps(self.setup)):
            raise SpaceError(f"{self.out_dir}: holds a calibration with another box, sample, seed, target, claims "
                             f"or start points; give another output folder (-o)")
        self._requeue_killed(study)
        return study

    def _requeue_killed(self, study) -> None:
        """A trial still 'running' was killed with its calibration: fail it and ask its parameters again."""
        running = study.get_trials(deepcopy=False, states=(self.optuna.trial.TrialState.RUNNING,))
        if not running:
            return
        killed = study.user_attrs.get("killed", [])
        for t in running:
            study.enqueue_trial(t.params, user_attrs=dict(t.user_attrs))
            study.tell(t.number, state=self.optuna.trial.TrialState.FAIL)
            killed.append(t.number)
        study.set_user_attr("killed", killed)
        self.log(f"resumed: trial {', '.join(str(t.number) for t in running)} was killed while running; "
                 f"its parameters are asked again")

    def counted(self) -> list:
        """The trials that count towards --trials: completed ones, and those that failed by themselves (a run
        failed, a cell undefined), not by a kill."""
        killed = set(self.study.user_attrs.get("killed", []))
        states = self.optuna.trial.TrialState
        return [t for t in self.study.get_trials(deepcopy=False)
                if t.state == states.COMPLETE or (t.state == states.FAIL and t.number not in killed)]

    # ------------------------------------------------------------------------------------------ running
    def evaluate(self, planner: Planner, params: dict[str, float], point: str, role: str) -> Evaluation:
        tasks = planner.tasks(params)
        stats = run_points(self.db, [(point, role, params, tasks)], sweep=point, **self.run_args)
        with Store(self.db) as store:
            rows = rows_of(store.rows(status=None), tasks)
        failed = sum(r["status"] != "ok" for r in rows)
        if failed:
            return Evaluation(params, None, len(rows), failed, stats.seconds, f"{failed} of {len(rows)} runs failed")
        claims = claims_miss(check_claims(build(rows)), self.claims)
        try:
            return Evaluation(params, loss(rows, self.paper), len(rows), 0, stats.seconds, claims=claims)
        except SpaceError as exc:  # a cell the runs leave undefined: Table I cannot score these parameters
            return Evaluation(params, None, len(rows), 0, stats.seconds, str(exc), claims=claims)

    def run(self, trials: int) -> None:
        states = self.optuna.trial.TrialState
        done = len(self.counted())
        if done:
            self.log(f"{done} of {trials} trials already stored in {self.out_dir / 'study.sqlite'}")
        while done < trials:
            trial = self.study.ask()
            params = suggest(trial, self.box)
            ev = self.evaluate(self.train, params, f"trial-{trial.number:04d}", "trial")
            if ev.loss is not None:
                trial.set_user_attr("rms_log_ratio", ev.loss.rms)
                trial.set_user_attr("cells", len(ev.loss.terms))
            if ev.claims is not None:
                trial.set_user_attr("claims_miss", ev.claims.value)   # over the claims of --claims, if given
                trial.set_user_attr("claims_holding", ev.claims.holding)
                trial.set_user_attr("claim_misses", ev.claims.misses)
            value = ev.value(self.target)
            if value is None:
                trial.set_user_attr("error", ev.error)
                self.study.tell(trial, state=states.FAIL)
                self.log(f"trial {trial.number}: failed, {ev.error} ({ev.seconds:.0f} s)")
            else:
                self.study.tell(trial, value)
                label = " (the defaults)" if trial.user_attrs.get("defaults") else ""
                self.log(f"trial {trial.number}{label}: loss {ev.text(self.target)}, {ev.runs} runs, "
                         f"{ev.seconds:.0f} s")
            done += 1

    def best(self):
        complete = self.study.get_trials(deepcopy=False, states=(self.optuna.trial.TrialState.COMPLETE,))
        if not complete:
            raise SpaceError("no trial completed, so there is nothing to write")
        return min(complete, key=lambda t: (t.value, t.number))

    def defaults_trial(self):
        complete = self.study.get_trials(deepcopy=False, states=(self.optuna.trial.TrialState.COMPLETE,))
        return next((t for t in complete if t.user_attrs.get("defaults")), None)


def commit() -> str:
    """The source's git commit (with '+changes' when its work tree differs), or 'unknown'."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=30)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if head.returncode:
        return "unknown"
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


def _toml_value(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and abs(v) < 2**53 else repr(float(v))


def calibrated_toml(params: dict[str, float], comments: list[str]) -> str:
    lines = [f"# {c}" if c else "#" for c in comments]
    lines += ["", "[sim]"] + [f"{k} = {_toml_value(v)}" for k, v in params.items()]
    return "\n".join(lines) + "\n"


def write_calibrated(path: Path, params: dict[str, float], comments: list[str]) -> None:
    # What is written must load as a configuration, before it replaces anything.
    SimConfig().replace(**params)
    with atomic_path(path) as tmp:
        tmp.write_text(calibrated_toml(params, comments), encoding="utf-8")


def _score_text(ev: Evaluation | None, target: str) -> str:
    if ev is None:
        return "not evaluated"
    return ev.text(target) if ev.value(target) is not None else f"none ({ev.error})"


TABLE1_WHAT = ["space-ti calibrate: the set of the paper's unstated parameters that fitted its Table I",
              "loss: mean squared natural log-ratio over the Table I cells the sample has (five contact rates,",
              f"SPACE's T_cov and 1 + delta/100 per dataset and N), contact rates floored at {RATE_FLOOR:g}"]


def _claims_words(claims: tuple[str, ...] | None) -> tuple[str, str]:
    """(the claims a search targets, and what it looks for), in words."""
    if claims is None:
        return "the seven claims", "its seven claims hold together"
    if len(claims) == 1:
        return f"claim {claims[0]}", f"claim {claims[0]} hold"
    listed = ", ".join(claims)
    return f"claims {listed}", f"claims {listed} hold together"


def what_lines(cal: Calibration) -> list[str]:
    """What the calibration fitted and by what loss, for the written file's comment block."""
    if cal.target == "table1":
        return TABLE1_WHAT
    which = _claims_words(cal.claims)[0]
    option = "" if cal.claims is None else f" --claims {','.join(cal.claims)}"
    return [f"space-ti calibrate --target claims{option}: the set of the paper's unstated parameters nearest to "
            "making",
            f"loss: mean over {which} of the squared natural log of the factor by which each claim's",
            "deciding number (worst over its checks) misses its range; 0 for a claim that holds"]


def summary_comments(cal: Calibration, best, test_best: Evaluation, test_defaults: Evaluation | None,
                     paper: Path) -> list[str]:
    defaults = cal.defaults_trial()
    head, *how = what_lines(cal)
    fitted = (f"({paper.name}) best on the training maps" if cal.target == "table1"
              else f"{_claims_words(cal.claims)[1]} on the training maps")
    train = (f"train loss {best.value:.4f} (RMS {math.sqrt(best.value):.3f}), trial {best.number}"
             + (" (the defaults)" if best.user_attrs.get("defaults") else ""))
    lines = [head, f"{fitted}; use it with --config (run, sweep, figure, reproduce).", "", train,
             f"test loss  {_score_text(test_best, cal.target)}",
             (f"defaults: train loss {defaults.value:.4f}, " if defaults else "defaults: ")
             + f"test loss {_score_text(test_defaults, cal.target)}",
             *how,
             f"trials: {len(cal.counted())} counted, TPE sampler seed {cal.seed}",
             f"sample: {json.dumps(cal.train.sample.describe())}",
             "training maps:"]
    for ds, specs in cal.train.maps().items():
        lines += [f"  {ds}: {s}" for s in specs]
    lines += ["test maps:"]
    for ds, specs in cal.test.maps().items():
        lines += [f"  {ds}: {s}" for s in specs]
    lines += ["box: " + ", ".join(f"{b.name} {b.lo:g}..{b.hi:g}" for b in cal.box), f"commit: {commit()}"]
    return lines

"""Fuzz the flags: random elements, random melt sequences, inverse round trips, bad inputs.

Run: ``.venv/bin/python benchmarks/fuzz.py [--elements 400] [--sequences 100] [--seed 0]``.
Each element gets ``--sequences`` random sequences of 2-4 melt steps (both tendons, zero-force
steps, forces up to 1000 N, both memory models), run as one batch. For every step it checks,
independently of the solver's own derivatives and diagnosis (one-sided finite differences of the
public ``potential_energy`` and the public ``joint_limits``):

* a step reported converged has a small stationarity residual at its free joints and theta within
  its limits (widened to include the reference), and one reported stable is a local minimum;
* a zero-force step keeps the frozen shape (reference memory; with the cast memory the solid
  joints keep it and the melted ones relax to flat, or spring back where they are clamped beyond
  a new limit), unless its bodies touch (self-contact);
* every stable equilibrium with no joint at a limit is reachable by inverse statics, whose
  non-negative forces give the angles back through forward statics (the round trip);
* with gravity (a random direction, 9.81 m/s^2, on a third of the elements) the same, on the full
  energy (``potential_energy(..., gravity=)``, ``inverse_statics(..., gravity=)``);
* with self-contact (half of the elements): no converged step interpenetrates
  (``body_separation`` below ``-CONTACT_TOL * length``), and a converged contact-limited step is
  a constrained minimum: no random contact-free shape within 1e-4 rad has lower energy.

It also feeds bad inputs to the public functions and counts how many raise the project's
``InputError``. The counts are printed; tests/test_fuzz.py runs a short version.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field

import numpy as np

import selaxis as sx
from selaxis.contact import CONTACT_TOL, body_separation
from selaxis.sequences import MeltState

#: Finite-difference step, rad, and the relative residual below which a joint counts as balanced.
H = 1e-7
RTOL = 1e-6


@dataclass
class Counts:
    steps: int = 0
    converged: int = 0
    stable: int = 0
    at_limit: int = 0
    clamped: int = 0
    false_converged: int = 0
    false_stable: int = 0
    outside_limits: int = 0
    zero_force_steps: int = 0
    zero_force_moved: int = 0
    zero_force_moved_unconverged: int = 0
    round_trips: int = 0
    unreachable: int = 0
    not_returned: int = 0
    non_unique: int = 0
    gravity_steps: int = 0
    contact_steps: int = 0
    contact_cases: int = 0
    interpenetrating: int = 0
    contact_not_minimum: int = 0
    bad_inputs: int = 0
    bad_inputs_refused: int = 0
    examples: list = field(default_factory=list)

    def add(self, other: Counts) -> None:
        for name in self.__dataclass_fields__:
            if name != "examples":
                setattr(self, name, getattr(self, name) + getattr(other, name))
        self.examples += other.examples[: max(0, 5 - len(self.examples))]


def random_element(rng: np.random.Generator) -> sx.Element:
    n = int(rng.integers(1, 6))
    length = float(rng.uniform(10.0, 40.0))
    width = float(rng.uniform(5.0, 40.0))
    offset = float(rng.uniform(0.5, 6.0))
    solid = float(rng.uniform(40.0, 300.0))
    diag = math.atan2(width, length)
    k = rng.uniform(5.0, 0.9 * solid, 3)
    cands = [
        sx.FoldLine(diag, float(k[0])),
        sx.FoldLine(-diag, float(k[1])),
        sx.FoldLine(math.pi / 2, float(k[2])),
    ]
    return sx.Element.uniform(
        n, length=length, width=width, offset=offset, solid_stiffness=solid, candidates=cands
    )


def random_forces(rng: np.random.Generator, b: int) -> np.ndarray:
    """Zero, one tendon, the other, or both; magnitudes log-uniform from 1e-15 to 1000 N."""
    mag = 10.0 ** rng.uniform(-3.0, 3.0, (b, 2))
    mag[rng.random((b, 2)) < 0.03] = 1e-15
    kind = rng.integers(0, 4, b)
    f = np.zeros((b, 2))
    f[kind == 1, 0] = mag[kind == 1, 0]
    f[kind == 2, 1] = mag[kind == 2, 1]
    f[kind == 3] = mag[kind == 3]
    return f


def fd_residual(el, axes, theta, forces, frozen, rest, lower, upper, gravity=None):
    """Independent residual (N·mm) and local-minimum test per joint, from one-sided differences
    of the public potential energy; a side beyond a limit is not asked."""
    n = el.n_segments
    eye = np.eye(n)[:, None, :]
    stack = np.concatenate([theta[None], theta[None] + H * eye, theta[None] - H * eye])  # (2N+1, B, N)
    V = sx.potential_energy(el, axes, stack, forces, frozen=frozen, rest=rest, gravity=gravity)
    v0, vp, vm = V[0], V[1 : n + 1].T, V[n + 1 :].T  # (B,), (B, N), (B, N)
    g_plus = (vp - v0[:, None]) / H
    g_minus = (v0[:, None] - vm) / H
    up_ok = theta + H <= upper
    down_ok = theta - H >= lower
    res = np.maximum(np.where(down_ok, g_minus, 0.0), np.where(up_ok, -g_plus, 0.0))
    res = np.maximum(res, 0.0)
    curv = np.abs(g_plus - g_minus) / H
    k = el.stiffness_table[np.arange(n), axes]
    rs = 0.0 if rest is None else rest
    arm = np.abs(el.tendon_z).max() + np.asarray(el.segment_lengths)
    scale = k * np.abs(theta - rs) + forces.sum(-1, keepdims=True) * arm + 1.0
    noise = 1e-15 * (np.abs(v0)[:, None] + 1.0) / H
    tol = RTOL * scale + H * curv + 100 * noise
    # A local minimum: neither allowed neighbour lies lower than the noise of V.
    drop = 100 * 1e-15 * (np.abs(v0)[:, None] + 1.0)
    minimum = np.where(up_ok, vp >= v0[:, None] - drop, True) & np.where(
        down_ok, vm >= v0[:, None] - drop, True
    )
    return res, tol, minimum


def contact_check(el, axes, eq, forces, frozen, rest, gravity, rng, c: Counts) -> np.ndarray:
    """Count interpenetrating converged cases, and contact-limited ones that are not constrained
    minima (a contact-free shape within 1e-6, 1e-5 or 1e-4 rad has lower energy: a descent along
    the contact can be that narrow, where larger moves interpenetrate); returns the touching
    cases."""
    limit = CONTACT_TOL * el.length
    sep = body_separation(el, axes, eq.theta, frozen=frozen)
    deep = eq.converged & (sep < -limit).any((-2, -1))
    c.interpenetrating += int(deep.sum())
    touch = np.asarray(eq.self_contact)
    c.contact_cases += int(touch.sum())
    idx = np.flatnonzero(eq.converged & touch)
    if idx.size:
        fz = frozen.flattened(eq.converged.shape).take(idx)
        rs = None if rest is None else rest[idx]
        kw = dict(frozen=fz, rest=rs, gravity=gravity)
        v0 = sx.potential_energy(el, axes[idx], eq.theta[idx], forces[idx], **kw)
        worse = np.zeros(idx.size, dtype=bool)
        for size in np.repeat([1e-6, 1e-5, 1e-4], 20):
            t = np.clip(
                eq.theta[idx] + size * rng.normal(size=eq.theta[idx].shape), eq.lower[idx], eq.upper[idx]
            )
            free = (body_separation(el, axes[idx], t, frozen=fz) >= 0.0).all((-2, -1))
            v = sx.potential_energy(el, axes[idx], t, forces[idx], **kw)
            worse |= free & (v < v0 - 1e-9 * (np.abs(v0) + 1.0))
        c.contact_not_minimum += int(worse.sum())
        for i in idx[worse][:2]:
            c.examples.append(("contact", axes[i].tolist(), forces[i].tolist(), eq.theta[i].tolist()))
    for i in np.flatnonzero(deep)[:2]:
        c.examples.append(("interpenetrating", axes[i].tolist(), forces[i].tolist(), eq.theta[i].tolist()))
    return touch


def check_sequences(
    el, rng, n_seq: int, memory: str, gravity=None, self_contact: bool = False
) -> tuple[Counts, list]:
    """Run ``n_seq`` random 2-4 step sequences on ``el`` as one batch; return counts and the
    stable, limit-free equilibria (not touching) for the inverse round trip."""
    c = Counts()
    n = el.n_segments
    n_steps = int(rng.integers(2, 5))
    state = MeltState(el, memory=memory, gravity=gravity, self_contact=self_contact)
    trips = []
    for _ in range(n_steps):
        axes = rng.integers(0, 4, (n_seq, n))
        forces = random_forces(rng, n_seq)
        before = state.frozen
        rest = np.where(axes != 0, -before.bend, 0.0) if memory == "cast" else None
        state = state.step(axes, forces, strict=False)
        eq = state.steps[-1].equilibrium
        lo, hi = sx.joint_limits(el, axes, frozen=before)
        # Widened to include the reference; a reference beyond a limit clamps the joint there.
        beyond = (lo > 1e-13) | (hi < -1e-13)
        c.clamped += int(beyond.any(-1).sum())
        lo = np.where(beyond, 0.0, np.minimum(lo, 0.0))
        hi = np.where(beyond, 0.0, np.maximum(hi, 0.0))
        res, tol, minimum = fd_residual(el, axes, eq.theta, forces, before, rest, eq.lower, eq.upper, gravity)
        touch = np.zeros(n_seq, dtype=bool)
        if self_contact:
            c.contact_steps += n_seq
            # Its neighbours come from a stream of their own (one draw here whatever the results),
            # so that later draws do not depend on how many cases converged in contact: two
            # versions of the solver then meet the same elements, sequences and forces.
            probe = np.random.default_rng(int(rng.integers(2**62)))
            touch = contact_check(el, axes, eq, forces, before, rest, gravity, probe, c)
        if gravity is not None:
            c.gravity_steps += n_seq
        outside = ((eq.theta < lo - 1e-12) | (eq.theta > hi + 1e-12)).any(-1)
        bad_res = (res > tol).any(-1)
        c.steps += n_seq
        c.converged += int(eq.converged.sum())
        c.stable += int((eq.converged & eq.stable).sum())
        c.at_limit += int(eq.at_limit.any(-1).sum())
        c.outside_limits += int(outside.sum())
        # A contact-limited step is not stationary: contact_check tests it.
        false_conv = eq.converged & (bad_res | outside) & ~touch
        c.false_converged += int(false_conv.sum())
        false_stab = eq.converged & eq.stable & ~minimum.all(-1) & ~touch
        c.false_stable += int(false_stab.sum())
        for i in np.flatnonzero(false_conv | false_stab)[:2]:
            c.examples.append(("flag", memory, axes[i].tolist(), forces[i].tolist(), eq.theta[i].tolist()))
        zero = (forces == 0.0).all(-1)
        c.zero_force_steps += int(zero.sum())
        bend = state.frozen.bend
        if memory == "reference":
            expect = before.bend
        else:
            # Melted joints relax to flat, unless clamped beyond a new limit: then they cool where
            # they are and spring back by k_melt / k_solid.
            clamped = np.where(beyond, (1.0 - sx.springback_fraction(el, axes)) * before.bend, 0.0)
            expect = np.where(axes != 0, clamped, before.bend)
        moved = zero & (np.abs(bend - expect).max(-1) > 1e-9)
        # With the weight a zero-force step sags; with self-contact a frozen shape cut along new
        # fold lines can overlap, and the contact pushes it apart.
        # A step flagged unconverged (a contact solve that failed) may leave the shape anywhere;
        # it is counted apart: the flag says so.
        if gravity is None:
            c.zero_force_moved += int((moved & ~touch & eq.converged).sum())
            c.zero_force_moved_unconverged += int((moved & ~touch & ~eq.converged).sum())
        ok = eq.converged & eq.stable & ~eq.at_limit.any(-1) & ~touch
        idx = np.flatnonzero(ok)
        if idx.size:
            trips.append(
                (
                    axes[idx],
                    eq.theta[idx],
                    eq.forces[idx],
                    before.flattened((n_seq,)).take(idx),
                    None if rest is None else rest[idx],
                )
            )
    return c, trips


def check_round_trips(el, trips, gravity=None) -> Counts:
    c = Counts()
    for axes, theta, forces, frozen, rest in trips:
        inv = sx.inverse_statics(  # the paper's (contact-free) model, as the replay below
            el, axes, theta, frozen=frozen, rest=rest, nearest=False, gravity=gravity, self_contact=False
        )
        back = sx.forward_statics(  # the round trip of inverse statics' own (contact-free) model
            el, axes, inv.forces_nonneg, frozen=frozen, rest=rest, strict=False, gravity=gravity,
            self_contact=False,
        )  # fmt: skip
        returned = back.converged & (np.abs(back.theta - theta).max(-1) <= 1e-6)
        c.round_trips += axes.shape[0]
        c.unreachable += int((~inv.reachable).sum())
        c.not_returned += int((inv.reachable & ~returned).sum())
        c.non_unique += int((~inv.forces_unique).sum())
        for i in np.flatnonzero(~inv.reachable | ~returned)[:2]:
            c.examples.append(("inverse", axes[i].tolist(), forces[i].tolist(), theta[i].tolist()))
    return c


def bad_inputs(el) -> Counts:
    """Every call must raise InputError (not return NaN, not a traceback of another kind)."""
    c = Counts()
    n = el.n_segments
    good_ax = np.zeros(n, dtype=int)
    calls = [
        lambda: sx.forward_statics(el, good_ax, (np.nan, 0.0)),
        lambda: sx.forward_statics(el, good_ax, (-1.0, 0.0)),
        lambda: sx.forward_statics(el, good_ax, (np.inf, 0.0)),
        lambda: sx.forward_statics(el, good_ax, (1.0,)),
        lambda: sx.forward_statics(el, np.full(n, 9), (1.0, 0.0)),
        lambda: sx.forward_statics(el, np.full(n, 0.5), (1.0, 0.0)),
        lambda: sx.forward_statics(el, good_ax, (1.0, 0.0), rest=np.full(n, np.nan)),
        lambda: sx.forward_statics(el, good_ax, (1.0, 0.0), tol=-1.0),
        lambda: sx.inverse_statics(el, good_ax, np.full(n, np.nan)),
        lambda: sx.inverse_statics(el, good_ax, np.zeros(n + 1)),
        lambda: MeltState(el, memory="plastic"),
        lambda: MeltState(el).step(good_ax, (True, False)),
        lambda: sx.run_sequence(el, [(good_ax,)]),
    ]
    for call in calls:
        c.bad_inputs += 1
        try:
            call()
        except sx.InputError:
            c.bad_inputs_refused += 1
    return c


def run(n_elements: int, n_sequences: int, seed: int = 0) -> Counts:
    rng = np.random.default_rng(seed)
    total = Counts()
    for e in range(n_elements):
        el = random_element(rng)
        memory = ("reference", "cast")[e % 2]
        gravity = None
        if e % 3 == 1:  # a random direction, 9.81 m/s^2
            g = rng.normal(size=3)
            gravity = tuple(float(x) for x in 9.81 * g / np.linalg.norm(g))
        c, trips = check_sequences(el, rng, n_sequences, memory, gravity, self_contact=e % 4 >= 2)
        total.add(c)
        total.add(check_round_trips(el, trips, gravity))
        if e % 10 == 0:
            total.add(bad_inputs(el))
    return total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--elements", type=int, default=400)
    ap.add_argument("--sequences", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    c = run(args.elements, args.sequences, args.seed)
    for name in Counts.__dataclass_fields__:
        if name != "examples":
            print(f"{name:22s} {getattr(c, name)}")
    print(f"seconds                {time.perf_counter() - t0:.1f}")
    for ex in c.examples:
        print("example", ex)


if __name__ == "__main__":
    main()

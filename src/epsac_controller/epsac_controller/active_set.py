"""Exact solutions on a guessed active set, with a certificate of optimality.

Both constrained problems of EPSAC are characterised by stacked KKT conditions over
the decision vector ``x`` (the moves ``U``, then the slacks of soft output bounds):

    M x + B_ownᵀ μ = b,    l ≤ B x ≤ u,
    μ_r ≥ 0 where row r is at its upper bound, μ_r ≤ 0 at its lower bound, μ_r = 0 off
    the active set.

- The QP (12), ``min ½xᵀPx + qᵀx`` s.t. ``l ≤ Bx ≤ u``: ``M = P``, ``B_own = B``,
  ``b = −q``.
- The constrained selfish game (docs/paper-errata.md §7): row block ``j`` of ``M x = b`` is
  player ``j``'s gradient condition, and ``B_own`` holds each constraint row restricted
  to the variables of the player that owns it (:mod:`~epsac_controller.nash`).

Every player's problem is a strictly convex QP, so these conditions are necessary and
sufficient: a point that satisfies them *is* the QP's minimiser, or an equilibrium. For a
guessed active set ``A`` (which rows hold at which bound) they are one linear system,
solved by :meth:`KktActiveSet.certify_set`, which then checks the rest — primal feasibility
and the multipliers' signs, each to ``1e-9`` relative to the magnitudes involved (and
``1e-9`` absolute for the rows, none for the multipliers: EPSAC's gradients are ~1e-9
in its flattest directions) — and
stationarity: explicitly, when the diagonally equilibrated KKT matrix of the set has a
condition number above ``1e6``; below, the solve through the equilibrated inverse is
accurate to about ``1e6·ε`` by construction. :meth:`KktActiveSet.refine` improves a
wrong guess as a primal-dual active-set method does (rows whose multiplier has the
wrong sign leave the set, the most violated rows join, never more than the variables),
never revisiting a set.

Speed: everything that depends on the active set only is computed once per set and
cached (the same set usually holds for many consecutive samples), so a certificate costs
two matrix-vector products: the solution, and every feasibility and sign test at once.
"""

from __future__ import annotations

import itertools
from typing import cast

import numpy as np
from numpy.typing import NDArray

__all__ = ["ActiveSet", "Candidate", "KktActiveSet"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Relative tolerance of every test of the certificate.
CERTIFICATE_TOL = 1e-9
#: Above this condition number (equilibrated), stationarity is checked explicitly.
WELL_CONDITIONED = 1e6


class ActiveSet:
    """One active set: its KKT matrix, and once it has been certified the products that
    make later certificates cheap (:meth:`KktActiveSet.prepare`)."""

    __slots__ = (
        "abs_top", "act", "at_lower", "at_upper", "check", "kkt", "kkt_top", "prepared",
        "rhs_index", "sign", "solve", "tests",
    )

    def __init__(self, at_lower: BoolArray, at_upper: BoolArray) -> None:
        self.at_lower, self.at_upper = at_lower, at_upper
        self.act = np.flatnonzero(at_lower | at_upper)
        self.kkt: FloatArray | None = None  # None when singular
        self.kkt_top: FloatArray | None = None  # [M, B_own_Aᵀ]
        self.abs_top: FloatArray | None = None  # |[M, B_own_Aᵀ]|
        self.rhs_index: NDArray[np.intp] | None = None  # [b; bounds of A] = v[rhs_index]
        self.sign: FloatArray | None = None  # +1 for rows at their upper bound, −1 lower
        self.solve: FloatArray | None = None  # v = [b; l; u] -> [x; μ_A]
        self.tests: FloatArray | None = None  # [v; |v|; 1] -> [x; μ_A; tests (>= 0)]
        self.check = True  # stationarity checked explicitly (until shown well-conditioned)
        self.prepared = False


class Candidate:
    """The solution of the KKT system for one active set.

    Attributes:
        certified: Feasible, multipliers of the right signs, stationary (see the module
            docstring): :attr:`x` is exact up to rounding.
        x: The point.
        active_set: The active set it solves (to certify it again with other vectors).
    """

    __slots__ = ("_b", "_lower", "_owner", "_sol", "_upper", "active_set", "certified", "x")

    def __init__(
        self,
        owner: KktActiveSet,
        entry: ActiveSet,
        sol: FloatArray,
        bounds: tuple[FloatArray, FloatArray, FloatArray],
        certified: bool,
    ) -> None:
        self._owner, self.active_set, self._sol = owner, entry, sol
        self._b, self._lower, self._upper = bounds
        self.certified = certified
        self.x = sol[: owner.n]

    @property
    def at_lower(self) -> BoolArray:
        return self.active_set.at_lower

    @property
    def at_upper(self) -> BoolArray:
        return self.active_set.at_upper

    @property
    def mu(self) -> FloatArray:
        """Multipliers of every row (zero off the active set)."""
        mu = np.zeros(self._owner.m)
        mu[self.active_set.act] = self._sol[self._owner.n :]
        return mu

    @property
    def Bx(self) -> FloatArray:
        """The rows' values ``B x``."""
        return self._owner.B @ self.x

    @property
    def residual(self) -> float:
        """``max(‖S (M x + B_ownᵀ μ − b)‖∞, bound violation)``, ``S`` the metric (units
        of ``x``); ``inf`` when the system is singular for this active set."""
        own = self._owner
        if self.active_set.kkt is None:
            return float("inf")
        stationarity = own.M @ self.x + own.B_own.T @ self.mu - self._b
        Bx = self.Bx
        lower, upper = self._lower, self._upper
        violation = float(np.max(np.maximum(lower - Bx, Bx - upper), initial=0.0))
        return max(float(np.max(np.abs(own.metric @ stationarity))), violation, 0.0)


class KktActiveSet:
    """The stacked KKT conditions of one configuration, solved for guessed active sets.

    Args:
        M: Stationarity matrix (``n × n``), positive diagonal.
        B: Constraint rows (``m × n``).
        B_own: ``B`` restricted to each row's owner's variables (``B`` for a QP).
        metric: Matrix turning a stationarity residual into units of ``x`` (e.g. the
            inverse of the owners' Hessians), used for :attr:`Candidate.residual`.
        cache_size: Active sets kept.
    """

    def __init__(
        self,
        M: FloatArray,
        B: FloatArray,
        B_own: FloatArray,
        metric: FloatArray,
        cache_size: int = 256,
    ) -> None:
        self.M = np.asarray(M, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.B_own = np.asarray(B_own, dtype=float)
        self.metric = np.asarray(metric, dtype=float)
        self.n = self.M.shape[0]
        self.m = self.B.shape[0]
        self._cache: dict[bytes, ActiveSet] = {}
        self._half = self.n + 2 * self.m
        self._work = np.ones(2 * self._half + 1)
        self._cache_size = int(cache_size)
        self._col_scale = 1.0 / np.sqrt(np.abs(np.diag(self.M)))
        scaled_rows = np.abs(self.B * self._col_scale)
        norms = np.sqrt((scaled_rows**2).sum(axis=1))
        self._row_norm = np.where(norms > 0.0, norms, 1.0)
        biggest = scaled_rows.max(axis=1) if self.m else np.ones(0)
        self._row_norm_inf = np.where(biggest > 0.0, biggest, 1.0)

    # ------------------------------------------------------------------ per active set
    def entry(self, at_lower: BoolArray, at_upper: BoolArray) -> ActiveSet:
        """The active set with these rows at their lower / upper bounds (built once, cached)."""
        key = at_lower.tobytes() + at_upper.tobytes()
        entry = self._cache.get(key)
        if entry is None:
            entry = self._build(at_lower.copy(), at_upper.copy())
            if len(self._cache) >= self._cache_size:
                self._cache.clear()
            self._cache[key] = entry
        return entry

    def _build(self, at_lower: BoolArray, at_upper: BoolArray) -> ActiveSet:
        entry = ActiveSet(at_lower, at_upper)
        n, m, act = self.n, self.m, entry.act
        k = act.size
        if k > n:  # more active rows than variables: singular
            return entry
        kkt = np.zeros((n + k, n + k))
        kkt[:n, :n] = self.M
        kkt[:n, n:] = self.B_own[act].T
        kkt[n:, :n] = self.B[act]
        entry.kkt = kkt
        entry.kkt_top = kkt[:n]
        entry.abs_top = np.abs(kkt[:n])
        entry.rhs_index = np.concatenate([np.arange(n), n + act + m * at_upper[act]])
        entry.sign = np.where(at_upper[act], 1.0, -1.0)
        return entry

    def prepare(self, entry: ActiveSet) -> None:
        """Precompute the fast certificate of a set (after it has been certified once).

        ``solve`` maps ``v = [b; l; u]`` to ``[x; μ_A]``; ``tests`` maps ``[v; |v|; 1]``
        to ``[x; μ_A]`` and every feasibility and sign test plus its tolerance: ``1e-9``
        relative to the magnitudes of the terms it sums, plus ``1e-9`` absolute for the
        rows (V, rad; none for the multipliers, whose scale is the gradient's). The inverse is
        taken of the diagonally equilibrated KKT matrix; when its condition number is
        above :data:`WELL_CONDITIONED`, the set stays on the explicit path
        (:meth:`_solve_checked`), where stationarity is tested too.
        """
        if entry.prepared or entry.kkt is None:
            return
        entry.prepared = True
        n, m, act = self.n, self.m, entry.act
        k = act.size
        kkt = entry.kkt
        d = np.ones(n + k)
        d[:n] = self._col_scale
        if k:
            d[n:] = 1.0 / self._row_norm_inf[act]
        scaled = d[:, None] * kkt * d[None, :]
        try:
            inv_scaled = np.linalg.inv(scaled)
        except np.linalg.LinAlgError:
            return
        # condition number in the 1-norm, from the inverse at hand
        cond = np.abs(scaled).sum(axis=0).max() * np.abs(inv_scaled).sum(axis=0).max()
        if not cond <= WELL_CONDITIONED:
            return  # stays on the explicit path
        inv = d[:, None] * inv_scaled * d[None, :]
        entry.check = False
        # solve = inv @ S, S selecting [b; the active rows' bounds] from v = [b; l; u]
        solve = np.zeros((n + k, n + 2 * m))
        solve[:, :n] = inv[:, :n]
        solve[:, n + act + m * entry.at_upper[act]] = inv[:, n:]
        bx = self.B @ solve[:n]
        terms = np.abs(self.B) @ np.abs(solve[:n])
        tests = np.zeros((2 * m + k, 2 * (n + 2 * m) + 1))
        w = n + 2 * m  # the tolerance half starts here
        rows = np.arange(m)
        tests[:m, :w] = bx  # B x − l ≥ 0
        tests[rows, n + rows] -= 1.0
        tests[m : 2 * m, :w] = -bx  # u − B x ≥ 0
        tests[m + rows, n + m + rows] += 1.0
        assert entry.sign is not None  # set with kkt by _build
        tests[2 * m :, :w] = entry.sign[:, None] * solve[n:]  # μ signs
        tests[:m, w : 2 * w] = CERTIFICATE_TOL * terms
        tests[rows, w + n + rows] += CERTIFICATE_TOL
        tests[m : 2 * m, w : 2 * w] = CERTIFICATE_TOL * terms
        tests[m + rows, w + n + m + rows] += CERTIFICATE_TOL
        # multipliers: relative to their terms only, no absolute floor (EPSAC's gradients
        # are ~1e-9 in its flattest directions; a degenerate zero multiplier that rounds
        # negative only costs one more active-set step)
        tests[2 * m :, w : 2 * w] = CERTIFICATE_TOL * np.abs(solve[n:])
        tests[: 2 * m, -1] = CERTIFICATE_TOL  # the rows' absolute 1e-9 (times w's last 1)
        # one product gives the solution and every test: [solve 0 0; tests]
        entry.tests = np.vstack([np.hstack([solve, np.zeros((n + k, w + 1))]), tests])
        entry.solve = solve

    def precompute(
        self, can_lower: BoolArray, can_upper: BoolArray, limit: int = 64
    ) -> int:
        """Build and prepare every active set of at most ``n`` rows, when there are at
        most ``limit`` of them (small problems, e.g. the paper's tuning: then no sample
        pays for a first encounter). ``can_lower``/``can_upper``: which bound of each row
        can be finite. Returns the number of sets prepared (0 when over the limit)."""
        sets: list[tuple[BoolArray, BoolArray]] = []
        for size in range(min(self.n, self.m) + 1):
            for rows in itertools.combinations(range(self.m), size):
                sides = [
                    ([-1] if can_lower[r] else []) + ([1] if can_upper[r] else []) for r in rows
                ]
                for choice in itertools.product(*sides):
                    at_lower = np.zeros(self.m, dtype=bool)
                    at_upper = np.zeros(self.m, dtype=bool)
                    for r, side in zip(rows, choice, strict=True):
                        (at_upper if side > 0 else at_lower)[r] = True
                    sets.append((at_lower, at_upper))
                    if len(sets) > limit:
                        return 0
        for at_lower, at_upper in sets:
            self.prepare(self.entry(at_lower, at_upper))
        return len(sets)

    # ------------------------------------------------------------------ certificate
    def certify_set(
        self, entry: ActiveSet, b: FloatArray, lower: FloatArray, upper: FloatArray
    ) -> Candidate:
        """Solve the conditions with the rows of ``entry`` (a set looked up by
        :meth:`entry`, or :attr:`Candidate.active_set`) held at their bounds; certify."""
        data = (b, lower, upper)
        if entry.kkt is None:
            return Candidate(self, entry, np.zeros(self.n + entry.act.size), data, False)
        n, m = self.n, self.m
        w = self._work  # [b; l; u; |b|; |l|; |u|; 1]
        w[:n] = b
        w[n : n + m] = lower
        w[n + m : self._half] = upper
        v = w[: self._half]
        if entry.check or entry.solve is None:
            ok, sol = self._solve_checked(entry, v, b)
            return Candidate(self, entry, sol, data, ok)
        np.abs(v, out=w[self._half : -1])
        out = entry.tests @ w
        k = n + entry.act.size
        return Candidate(self, entry, out[:k], data, bool(out[k:].min() >= 0.0))

    def _solve_checked(
        self, entry: ActiveSet, v: FloatArray, b: FloatArray
    ) -> tuple[bool, FloatArray]:
        """LU solve (refined once when not stationary), every test explicit: for sets
        not yet prepared, and ill-conditioned ones."""
        n, m = self.n, self.m
        kkt, top, abs_top, sign = entry.kkt, entry.kkt_top, entry.abs_top, entry.sign
        assert kkt is not None and top is not None and abs_top is not None and sign is not None
        rhs = v[entry.rhs_index]
        try:
            sol = cast(FloatArray, np.linalg.solve(kkt, rhs))
            r = top @ sol - b
            tol = CERTIFICATE_TOL * (abs_top @ np.abs(sol) + np.abs(b))
            if not (np.abs(r) <= tol).all():
                sol = sol + cast(FloatArray, np.linalg.solve(kkt, rhs - kkt @ sol))
                r = top @ sol - b
                tol = CERTIFICATE_TOL * (abs_top @ np.abs(sol) + np.abs(b))
                if not (np.abs(r) <= tol).all():
                    return False, sol
        except np.linalg.LinAlgError:
            return False, np.zeros(n + entry.act.size)
        Bx = self.B @ sol[:n]
        mu = sign * sol[n:]
        feasible = np.concatenate([Bx - v[n : n + m], v[n + m :] - Bx])
        tol_rows = CERTIFICATE_TOL * (1.0 + np.concatenate([np.abs(Bx), np.abs(Bx)]))
        ok = bool((feasible >= -tol_rows).all() and (mu >= 0.0).all())
        return ok, sol

    def refine(
        self,
        b: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        at_lower: BoolArray,
        at_upper: BoolArray,
        max_iter: int,
    ) -> tuple[Candidate | None, int]:
        """Primal-dual active-set iteration from a guess; ``(certified candidate, tries)``.

        Returns ``(None, tries)`` when no certified point is found within ``max_iter``
        linear solves, when a set repeats (a cycle) or when a system is singular.
        """
        seen: set[bytes] = set()
        tries = 0
        while tries < max_iter:
            key = at_lower.tobytes() + at_upper.tobytes()
            if key in seen:
                break
            seen.add(key)
            tries += 1
            entry = self.entry(at_lower, at_upper)
            cand = self.certify_set(entry, b, lower, upper)
            if cand.certified:
                return cand, tries
            if entry.kkt is None:
                break
            at_lower, at_upper = self.next_guess(cand, lower, upper)
        return None, tries

    def next_guess(
        self, cand: Candidate, lower: FloatArray, upper: FloatArray
    ) -> tuple[BoolArray, BoolArray]:
        """One primal-dual active-set step from an uncertified candidate.

        Rows whose multiplier has the wrong sign leave the set; rows the candidate
        violates join it, the most violated first (violations measured in the
        equilibrated metric), no more than keep the set at ``n`` rows: adding every
        violated row at once fails on nearly parallel rows (the output bounds over a
        horizon), where one of them is typically the binding one.
        """
        Bx, mu = cand.Bx, cand.mu
        slack = CERTIFICATE_TOL * (1.0 + np.abs(Bx))
        keep_lower = cand.at_lower & (mu <= 0.0)
        keep_upper = cand.at_upper & (mu >= 0.0)
        excess_lower = lower - slack - Bx
        excess_upper = Bx - upper - slack
        add_lower, add_upper = excess_lower > 0.0, excess_upper > 0.0
        room = self.n - int(np.count_nonzero(keep_lower | keep_upper))
        adding = np.flatnonzero(add_lower | add_upper)
        if adding.size > max(room, 1):
            excess = np.maximum(excess_lower, excess_upper)[adding] / self._row_norm[adding]
            chosen = adding[np.argsort(-excess)[: max(room, 1)]]
            add_lower = np.zeros_like(add_lower)
            add_upper = np.zeros_like(add_upper)
            add_lower[chosen] = excess_lower[chosen] > 0.0
            add_upper[chosen] = ~add_lower[chosen]
        at_lower = keep_lower | add_lower
        at_upper = (keep_upper | add_upper) & ~at_lower
        return at_lower, at_upper

    def guess(
        self, x: FloatArray, y: FloatArray | None, lower: FloatArray, upper: FloatArray
    ) -> tuple[BoolArray, BoolArray]:
        """Active set suggested by an approximate primal (and dual) solution.

        With multipliers ``y`` (OSQP's sign convention, as :attr:`Candidate.mu`), a row
        is taken at a bound when its multiplier outweighs its distance to that bound, as
        OSQP's polishing does; without, when it is within ``1e-7`` (relative) of it.
        """
        Bx = self.B @ x
        if y is None:
            near = 1e-7 * (1.0 + np.abs(Bx))
            at_lower = Bx - lower <= near
            at_upper = (upper - Bx <= near) & ~at_lower
        else:
            at_lower = Bx - lower < -y
            at_upper = (upper - Bx < y) & ~at_lower
        return at_lower, at_upper

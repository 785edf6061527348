"""The project's planner against peers on one reference problem, side by side in one process
(``python -m react_mpc.bench latency --peers``).

The scene: a straight one-lane road (``Road.straight(lanes=1)``, the lane centred on y = 0),
the ego (sedan) at the origin at 15 m/s, one car 25 m ahead in the ego's lane at 5 m/s,
which keeps its speed (so a constant-velocity prediction is exact). One lane, so that
every controller has the same choice — brake and follow — and their loops can be compared.

The reference OCP, written once in CasADi and handed to every peer unchanged:

* the kinematic bicycle of ``vehicle/bicycle.py`` (centre-of-gravity reference), states
  (x, y, ψ, v, a, δ) with the inputs in force as states and their rates (ȧ, δ̇) as the
  controls — the layout of the project's own problem, so jerk and steering-rate limits are
  bounds; one RK4 step of dt = 0.1 s per stage, the inputs over stage k being
  (a_k + ȧ_k·dt, δ_k + δ̇_k·dt) = (a_{k+1}, δ_{k+1}); N = 30 stages;
* the cost Σ_{k<N} [ℓ(x_k) + ρ_k(x_k) + ½·w_ȧ·(ȧ_k·dt)² + ½·w_δ̇·(δ̇_k·dt)²] + terminal·ℓ_track(x_N) + ℓ_comfort(x_N) + ρ_N(x_N),
  with ℓ = ½·w_lat·y² + ½·w_ψ·ψ² + ½·w_v·(v − 15)² (tracking) + ½·w_a·a² + ½·w_δ·δ² (comfort) and
  the weights of ``models/controller.toml`` [default.weights] (the project's own
  tracking and comfort weights: heading 10, speed 0.5, accel 0.05, steer 1,
  accel_rate 12, steer_rate 100, terminal 5) but the lateral weight :data:`LATERAL_WEIGHT`
  = 300 /m² (the project's 1 /m² left the OCP a saddle on the lane centre); the risk term of issue 27,
  ρ_k = 300·exp(−(dx_k²/36 + dy_k²/2.56)), (dx_k, dy_k) the ego's position relative to
  the car's predicted position at stage k (x_0 is fixed, so its stage cost is a constant:
  the form do-mpc's stage and terminal cost take);
* the limits of ``models/vehicles.toml`` [sedan]: a ∈ [−max_brake, max_accel], |δ| ≤ max_steer,
  |ȧ| ≤ max_jerk, |δ̇| ≤ max_steer_rate, 0 ≤ v ≤ max_speed, |v²·sin β / l_r| ≤ max_lateral_accel,
  and the ego body inside the lane (|y| ≤ half the lane width − half the ego width);
* the ego behind the car: x_car,k − x_k ≥ (L_ego + L_car)/2 + :data:`MIN_GAP` at stages 1..N, a
  hard constraint (the Gaussian alone, a soft cost of bounded height, leaves the OCP a second
  local minimum straight through the car, and every peer, warm-started from the constant-speed
  guess, took it: min gaps of −4 m at 15–19 m/s).

The controllers, each in its own 51-step closed loop through the same RK4 plant
(:class:`~react_mpc.vehicle.plant.Plant`), the loops interleaved step by step (and the
order within a step rotated) so that whatever state the machine is in hits all alike:

* ``casadi+ipopt``: a plain ``nlpsol`` with IPOPT (its default options, exact Hessian),
  warm-started from the previous solution shifted one stage;
* ``plain rti``: one SQP iteration per step — the OCP linearised by CasADi (exact
  gradient, the tracking terms' constant Hessian, the risk term's 2 × 2 position Hessian
  per stage projected onto the PSD cone), one OSQP solve (set up once, warm-started),
  from the shifted previous solution;
* ``do-mpc``: do-mpc's ``MPC`` on the same discrete model, cost and bounds (needs the
  ``peers`` extra; without it the row says how to install it);
* ``project rti+hpipm`` and ``project ipopt``: the project's :class:`~react_mpc.planner.Planner`
  (its default set, and its IPOPT backend) on the same scene, as ``EgoState`` + one
  ``Participant`` on the road — its own cost (REACT's field, not the Gaussian) and its
  supervisor; the same scene, not the same NLP.

Reported per controller: median and p99 step time, the ratio of each to the project's
step, for the plain RTI and the project the "solver part" (the linearisation and the QP:
``Plan.timing`` linearisation + qp; the plain RTI's own two) and its ratio, and as sanity
each loop's final state, its smallest bumper-to-bumper gap to the car and its failures
(the project: fallbacks; the peers: solves that did not succeed).

Timing is what this module measures: it reads the clock for the figures only.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Callable

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sparse

from ..params import vehicle_parameters
from ..planner.prediction import constant_velocity
from ..scene import EgoState, Participant, Road
from ..vehicle.bicycle import lateral_acceleration
from ..vehicle.plant import Plant

#: The reference problem of issue 27.
HORIZON, DT, STEPS = 30, 0.1, 51
EGO_SPEED, CAR_GAP, CAR_SPEED = 15.0, 25.0, 5.0  # [m/s], [m] centre to centre, [m/s]
#: The Gaussian risk term: peak [cost units] and the squared length scales along / across [m²].
RISK_PEAK, RISK_ALONG, RISK_ACROSS = 300.0, 36.0, 2.56
#: The smallest bumper-to-bumper gap the reference OCP allows behind the car [m] (a hard constraint: with the
#: Gaussian alone the OCP has a second local minimum through the car, which every peer found; see design choice).
MIN_GAP = 2.0
#: The reference OCP's lateral tracking weight [1/m²], above the Gaussian's lateral curvature at its crest,
#: 2·300/2.56 = 234 /m²: with the project's weight of 1 the lane centre behind the car is a saddle of the OCP,
#: on which plain IPOPT crawled (800–1,300 iterations a step, "acceptable" only) and do-mpc fell to one side.
LATERAL_WEIGHT = 300.0
NX, NU = 6, 2
#: How to get do-mpc, said in its row when it is missing.
DO_MPC_HINT = 'pip install "react-mpc[peers]"  (or: pip install "do-mpc>=5")'


def scene() -> tuple[EgoState, Participant, Road]:
    """The reference scene: the ego, the car ahead, the one-lane road."""
    road = Road.straight(lanes=1)
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=EGO_SPEED, acceleration=0.0, steering=0.0)
    car = Participant(kind="car", x=CAR_GAP, y=0.0, heading=0.0, speed=CAR_SPEED)
    return ego, car, road


def car_prediction(car: Participant, horizon: int = HORIZON, dt: float = DT) -> np.ndarray:
    """The car's (x, y) at stages 0..N, constant velocity (the planner's own model): (N+1, 2)."""
    return constant_velocity(car, dt * np.arange(horizon + 1))[:, :2]


class ReferenceOCP:
    """The reference OCP in CasADi (see the module docstring): the symbols, cost, constraints
    and bounds every peer is given. ``z`` = (x_0, u_0, x_1, u_1, …, u_{N−1}, x_N); the
    parameter ``p`` = (x_0 (6), the car's predicted (x, y) at stages 0..N)."""

    def __init__(self, vehicle: str = "sedan", weights=None, horizon: int = HORIZON, dt: float = DT):
        from ..planner import controller_parameters

        self.vehicle = vehicle_parameters(vehicle)
        self.weights = (dataclasses.replace(controller_parameters().weights, lateral=LATERAL_WEIGHT)
                        if weights is None else weights)
        self.N, self.dt = horizon, dt
        v = self.vehicle
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        self.discrete = ca.Function("step", [x, u], [self._rk4(x, u)])
        car = ca.SX.sym("car", 2)
        self.stage_cost = ca.Function("stage", [x, u, car], [self._tracking(x) + self._comfort(x, u) + self._risk(x, car)])
        self.terminal_cost = ca.Function("terminal", [x, car], [self.weights.terminal * self._tracking(x)
                                                                + self._comfort(x, ca.DM.zeros(NU)) + self._risk(x, car)])
        self.lateral_accel = ca.Function("lat", [x], [self._lateral(x)])
        # Centre to centre along the road (x), less the half-lengths and the margin: ≥ 0.
        self.clear = 0.5 * (self.vehicle.length + Participant(kind="car", x=0.0, y=0.0, heading=0.0, speed=0.0).length) \
            + MIN_GAP
        self.behind = ca.Function("behind", [x, car], [car[0] - x[0] - self.clear])
        N = horizon
        self.nz = NX * (N + 1) + NU * N
        stride = NX + NU
        self.ix = np.array([[k * stride + i for i in range(NX)] for k in range(N + 1)])
        self.iu = np.array([[k * stride + NX + i for i in range(NU)] for k in range(N)])
        z, p = ca.SX.sym("z", self.nz), ca.SX.sym("p", NX + 2 * (N + 1))
        X = [z[self.ix[k]] for k in range(N + 1)]
        U = [z[self.iu[k]] for k in range(N)]
        cars = ca.reshape(p[NX:], 2, N + 1)
        f = sum(self.stage_cost(X[k], U[k], cars[:, k]) for k in range(N)) + self.terminal_cost(X[N], cars[:, N])
        g = [X[0] - p[:NX]]
        for k in range(N):
            g += [self.discrete(X[k], U[k]) - X[k + 1], self.lateral_accel(X[k + 1]), self.behind(X[k + 1], cars[:, k + 1])]
        self.z, self.p, self.f, self.g = z, p, f, ca.vertcat(*g)
        self.ng = self.g.numel()
        lat = v.max_lateral_accel
        lbg, ubg = [np.zeros(NX)], [np.zeros(NX)]
        for _ in range(N):
            lbg += [np.zeros(NX), [-lat], [0.0]]
            ubg += [np.zeros(NX), [lat], [np.inf]]
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.x_low, self.x_high, self.u_low, self.u_high = self.box()
        self.lbz, self.ubz = np.empty(self.nz), np.empty(self.nz)
        self.lbz[self.ix], self.ubz[self.ix] = self.x_low, self.x_high
        self.lbz[self.iu], self.ubz[self.iu] = self.u_low, self.u_high

    def box(self):
        """Bounds of a state (x, y, ψ, v, a, δ) and of a control (ȧ, δ̇)."""
        v, road = self.vehicle, Road.straight(lanes=1)
        band = 0.5 * road.lanes[0].width - 0.5 * v.width
        inf = np.inf
        return (np.array([-inf, -band, -inf, 0.0, -v.max_brake, -v.max_steer]),
                np.array([inf, band, inf, v.max_speed, v.max_accel, v.max_steer]),
                np.array([-v.max_jerk, -v.max_steer_rate]), np.array([v.max_jerk, v.max_steer_rate]))

    def _rk4(self, x, u):
        from ..vehicle.bicycle import KinematicBicycle

        applied = x[4:6] + self.dt * u
        pose = KinematicBicycle(self.vehicle, self.dt).discrete(x[0:4], applied)
        return ca.vertcat(pose, applied)

    def _lateral(self, x):
        return lateral_acceleration(x[3], x[5], self.vehicle)  # the project's formula, symbolically

    def _tracking(self, x):
        w = self.weights
        return 0.5 * (w.lateral * x[1] ** 2 + w.heading * x[2] ** 2 + w.speed * (x[3] - EGO_SPEED) ** 2)

    def _comfort(self, x, u):
        w, dt = self.weights, self.dt
        return 0.5 * (w.accel * x[4] ** 2 + w.steer * x[5] ** 2
                      + w.accel_rate * (dt * u[0]) ** 2 + w.steer_rate * (dt * u[1]) ** 2)

    @staticmethod
    def _risk(x, car):
        dx, dy = x[0] - car[0], x[1] - car[1]
        return RISK_PEAK * ca.exp(-(dx ** 2 / RISK_ALONG + dy ** 2 / RISK_ACROSS))

    def parameters(self, state: np.ndarray, car: Participant) -> np.ndarray:
        return np.r_[state, car_prediction(car, self.N, self.dt).ravel()]

    def initial_guess(self, state: np.ndarray) -> np.ndarray:
        """Zero rates from ``state``: the inputs in force held over the horizon."""
        z = np.zeros(self.nz)
        x = np.asarray(state, float)
        for k in range(self.N + 1):
            z[self.ix[k]] = x
            if k < self.N:
                x = np.asarray(self.discrete(x, np.zeros(NU))).ravel()
        return z

    def shifted(self, z: np.ndarray, state: np.ndarray) -> np.ndarray:
        """The previous solution one stage on: its stages 1..N, the last repeated, with x_0 = ``state``."""
        X, U = z[self.ix], z[self.iu]
        out = np.empty(self.nz)
        out[self.ix] = np.r_[X[1:], X[-1:]]
        out[self.iu] = np.r_[U[1:], U[-1:]]
        out[self.ix[0]] = state
        return out

    def applied(self, z: np.ndarray) -> np.ndarray:
        """The inputs (a, δ) in force over stage 0 of a solution."""
        return z[self.ix[1, 4:6]]


class IpoptPeer:
    """A plain CasADi ``nlpsol`` + IPOPT on the reference OCP (IPOPT's defaults; quiet),
    warm-started from the shifted previous solution."""

    name = "casadi+ipopt"

    def __init__(self, ocp: ReferenceOCP):
        self.ocp = ocp
        self.solver = ca.nlpsol("peer_ipopt", "ipopt", {"x": ocp.z, "p": ocp.p, "f": ocp.f, "g": ocp.g},
                                {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}})
        self.z: np.ndarray | None = None

    def step(self, state: np.ndarray, car: Participant) -> dict:
        ocp = self.ocp
        guess = ocp.initial_guess(state) if self.z is None else ocp.shifted(self.z, state)
        out = self.solver(x0=guess, p=ocp.parameters(state, car), lbx=ocp.lbz, ubx=ocp.ubz, lbg=ocp.lbg, ubg=ocp.ubg)
        stats = self.solver.stats()
        self.z = np.asarray(out["x"]).ravel()
        return {"control": ocp.applied(self.z), "ok": bool(stats["success"]), "iterations": int(stats["iter_count"])}


class RTIPeer:
    """A plain hand-written real-time iteration: one SQP step per control step, the QP from
    CasADi's linearisation at the shifted previous solution, solved by OSQP (set up once,
    only its values updated, warm-started)."""

    name = "plain rti"

    def __init__(self, ocp: ReferenceOCP, eps: float = 1e-4):
        self.ocp = ocp
        z, p = ocp.z, ocp.p
        N = ocp.N
        # The risk term's Hessian per stage over the position (x, y): the rest of the cost is
        # quadratic (its Hessian a constant), the risk term the only indefinite part.
        cars = ca.reshape(p[NX:], 2, N + 1)
        risk = [ReferenceOCP._risk(z[ocp.ix[k]], cars[:, k]) for k in range(N + 1)]
        positions = [z[ocp.ix[k, :2]] for k in range(N + 1)]
        blocks = ca.vertcat(*[ca.reshape(ca.hessian(r, q)[0], 4, 1) for r, q in zip(risk[1:], positions[1:])])
        quadratic = ocp.f - sum(risk)  # x_0 is fixed: its risk term has no say in the step
        hessian = ca.hessian(quadratic, z)[0]
        self._constant = ca.Function("h", [z, p], [hessian])  # constant: evaluated once
        self._linearise = ca.Function("lin", [z, p], [ca.gradient(ocp.f, z), blocks, ocp.g, ca.jacobian(ocp.g, z)])
        sp = ca.jacobian(ocp.g, z).sparsity()
        colind, row = sp.get_ccs()
        self._J_pattern = sparse.csc_matrix((np.ones(sp.nnz()), row, colind), shape=(ocp.ng, ocp.nz))
        H = sparse.csc_matrix(np.asarray(ca.DM(self._constant(np.zeros(ocp.nz), np.zeros(p.numel())))))
        self._H0 = sparse.triu(H + 1e-6 * sparse.identity(ocp.nz)).tocsc()
        pos = ocp.ix[1:, :2]  # (N, 2)
        ii, jj = np.r_[pos[:, 0], pos[:, 0], pos[:, 1]], np.r_[pos[:, 0], pos[:, 1], pos[:, 1]]
        pattern = (abs(self._H0) + sparse.csc_matrix((np.ones(len(ii)), (ii, jj)), shape=H.shape)).tocsc()
        pattern.sort_indices()
        self._P = pattern
        base = self._H0.tocoo()
        self._base = np.zeros(pattern.nnz)
        self._base[self._at(pattern, base.row, base.col)] = base.data
        self._block_at = [self._at(pattern, pos[:, 0], pos[:, 0]), self._at(pattern, pos[:, 0], pos[:, 1]),
                          self._at(pattern, pos[:, 1], pos[:, 1])]
        A = sparse.vstack([self._J_pattern, sparse.identity(ocp.nz, format="csc")], format="csc")
        A.sort_indices()
        Jc = self._J_pattern.tocoo()
        self._J_at = self._at(A, Jc.row, Jc.col)
        self._A, self._Ax = A, A.data.copy()
        self._eps = eps
        self._qp: osqp.OSQP | None = None
        self.z: np.ndarray | None = None
        self.timing = {"linearisation": 0.0, "qp": 0.0}

    @staticmethod
    def _at(matrix, rows, cols) -> np.ndarray:
        out = np.empty(len(rows), dtype=np.int64)
        for n, (r, c) in enumerate(zip(rows, cols)):
            lo, hi = matrix.indptr[c], matrix.indptr[c + 1]
            out[n] = lo + np.searchsorted(matrix.indices[lo:hi], r)
        return out

    def step(self, state: np.ndarray, car: Participant) -> dict:
        ocp = self.ocp
        began = time.perf_counter()
        z = ocp.initial_guess(state) if self.z is None else ocp.shifted(self.z, state)
        q, blocks, g, J = self._linearise(z, ocp.parameters(state, car))
        q, g = np.asarray(q).ravel(), np.asarray(g).ravel()
        Jx = np.asarray(J.nonzeros())
        b = np.asarray(blocks).reshape(-1, 2, 2)  # column-major 2 × 2 per stage: symmetric
        values, vectors = np.linalg.eigh(0.5 * (b + np.swapaxes(b, 1, 2)))
        psd = (vectors * np.maximum(values, 0.0)[:, None, :]) @ np.swapaxes(vectors, 1, 2)
        Px = self._base.copy()
        Px[self._block_at[0]] += psd[:, 0, 0]
        Px[self._block_at[1]] += psd[:, 0, 1]
        Px[self._block_at[2]] += psd[:, 1, 1]
        self._Ax[self._J_at] = Jx
        lower = np.r_[ocp.lbg - g, ocp.lbz - z]
        upper = np.r_[ocp.ubg - g, ocp.ubz - z]
        lower[ocp.ng + ocp.ix[0]] = upper[ocp.ng + ocp.ix[0]] = 0.0  # x_0 is the measured state
        linearised = time.perf_counter()
        if self._qp is None:
            self._P.data[:] = Px
            self._A.data[:] = self._Ax
            self._qp = osqp.OSQP()
            self._qp.setup(self._P, q, self._A, lower, upper, verbose=False, polishing=False, warm_starting=True,
                           eps_abs=self._eps, eps_rel=self._eps, max_iter=4000, adaptive_rho_interval=50)
        else:
            self._qp.update(Px=Px, Ax=self._Ax, q=q, l=lower, u=upper)
        result = self._qp.solve(raise_error=False)
        solved = time.perf_counter()
        self.timing = {"linearisation": linearised - began, "qp": solved - linearised}
        ok = result.info.status_val in (int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE))
        step = np.asarray(result.x) if ok else np.zeros(ocp.nz)
        self.z = np.clip(z + np.nan_to_num(step), ocp.lbz, ocp.ubz)
        return {"control": ocp.applied(self.z), "ok": ok, "iterations": int(result.info.iter)}


class DoMPCPeer:
    """do-mpc's ``MPC`` on the reference OCP: a discrete model (the same RK4), the same stage
    and terminal cost, bounds and lateral-acceleration constraint; the car's prediction a
    time-varying parameter. do-mpc warm-starts each solve from its previous one."""

    name = "do-mpc"

    def __init__(self, ocp: ReferenceOCP):
        with warnings.catch_warnings():  # do-mpc announces its optional features on import
            warnings.simplefilter("ignore")
            import do_mpc
        self.ocp = ocp
        model = do_mpc.model.Model("discrete", "SX")
        x = model.set_variable("_x", "x", shape=(NX, 1))
        u = model.set_variable("_u", "u", shape=(NU, 1))
        car = model.set_variable("_tvp", "car", shape=(2, 1))
        model.set_rhs("x", ocp.discrete(x, u))
        model.set_expression("lateral", ocp.lateral_accel(x))
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = ocp.N
        mpc.settings.t_step = ocp.dt
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0}
        mpc.set_objective(lterm=ocp.stage_cost(x, u, car), mterm=ocp.terminal_cost(x, car))
        mpc.bounds["lower", "_x", "x"] = np.where(np.isfinite(ocp.x_low), ocp.x_low, -1e20)
        mpc.bounds["upper", "_x", "x"] = np.where(np.isfinite(ocp.x_high), ocp.x_high, 1e20)
        mpc.bounds["lower", "_u", "u"] = ocp.u_low
        mpc.bounds["upper", "_u", "u"] = ocp.u_high
        lat = ocp.vehicle.max_lateral_accel
        mpc.set_nl_cons("lateral_up", model.aux["lateral"], ub=lat)
        mpc.set_nl_cons("lateral_down", -model.aux["lateral"], ub=lat)
        mpc.set_nl_cons("behind", -ocp.behind(x, car), ub=0.0)
        template = mpc.get_tvp_template()
        self._car = scene()[1]  # set_tvp_fun calls the function once to check it

        def tvp(_t):
            prediction = car_prediction(self._car, ocp.N, ocp.dt)
            for k in range(ocp.N + 1):
                template["_tvp", k, "car"] = prediction[k]
            return template

        mpc.set_tvp_fun(tvp)
        mpc.setup()
        self.mpc = mpc
        self._started = False

    def step(self, state: np.ndarray, car: Participant) -> dict:
        self._car = car
        if not self._started:
            self.mpc.x0 = state
            self.mpc.set_initial_guess()
            self._started = True
        u = np.asarray(self.mpc.make_step(np.asarray(state, float).reshape(-1, 1))).ravel()
        stats = self.mpc.solver_stats
        applied = np.asarray(state, float)[4:6] + self.ocp.dt * u
        return {"control": applied, "ok": bool(stats["success"]), "iterations": int(stats["iter_count"])}


class ProjectPeer:
    """The project's :class:`~react_mpc.planner.Planner` on the scene (``backend``: its solver)."""

    def __init__(self, backend: str = "rti"):
        from ..planner import Planner

        self.planner = Planner(backend=backend)
        self.name = "project " + ("rti+" + self.planner.parameters.solver.qp_solver if backend == "rti" else backend)
        self.timing = {"linearisation": 0.0, "qp": 0.0}
        self.plan = None
        self._ego, _, self._road = scene()

    def step(self, state: np.ndarray, car: Participant) -> dict:
        ego, road = self._ego, self._road
        ego = dataclasses.replace(ego, x=state[0], y=state[1], heading=state[2], speed=state[3],
                                  acceleration=float(state[4]), steering=float(state[5]))
        plan = self.planner.step(ego, [car], road, desired_speed=EGO_SPEED)
        self.plan = plan
        self.timing = {"linearisation": plan.timing["linearisation"], "qp": plan.timing["qp"]}
        return {"control": np.asarray(plan.controls[0]), "ok": not plan.fallback, "iterations": int(plan.iterations),
                "status": plan.status}


def make_peers(do_mpc: bool = True) -> tuple[list, str | None]:
    """The controllers compared, and why do-mpc is missing (None: it is there)."""
    ocp = ReferenceOCP()
    peers = [ProjectPeer("rti"), ProjectPeer("ipopt"), IpoptPeer(ocp), RTIPeer(ocp)]
    missing = None
    if do_mpc:
        try:
            peers.append(DoMPCPeer(ocp))
        except ImportError:
            missing = f"do-mpc is not installed: {DO_MPC_HINT}"
    return peers, missing


def _summary(samples) -> dict:
    samples = np.asarray(samples)
    return {"median_ms": float(1e3 * np.median(samples)), "p99_ms": float(1e3 * np.percentile(samples, 99))}


def peers_latency(steps: int = STEPS, do_mpc: bool = True, peers=None,
                  progress: Callable[[int, int], None] | None = None) -> dict:
    """Every controller's closed loop of ``steps`` steps on the reference scene, interleaved
    step by step (the order rotated each step); the figures of the module docstring.
    ``peers``: the controllers (default :func:`make_peers`)."""
    missing = None
    if peers is None:
        peers, missing = make_peers(do_mpc)
    vehicle = vehicle_parameters("sedan")
    ego, car0, _ = scene()
    start = np.array([ego.x, ego.y, ego.heading, ego.speed, 0.0, 0.0])
    loops = []
    for peer in peers:
        loops.append({"peer": peer, "plant": Plant(vehicle, DT, np.zeros(2)), "state": start.copy(), "car": car0,
                      "times": [], "solver": [], "failures": 0, "iterations": [], "gap": np.inf, "statuses": {}})
    half_lengths = 0.5 * (vehicle.length + car0.length)
    for k in range(steps):
        order = loops[k % len(loops):] + loops[:k % len(loops)]
        for loop in order:
            peer, state, car = loop["peer"], loop["state"], loop["car"]
            began = time.perf_counter()
            out = peer.step(state, car)
            loop["times"].append(time.perf_counter() - began)
            timing = getattr(peer, "timing", None)
            if timing is not None:
                loop["solver"].append(timing["linearisation"] + timing["qp"])
            loop["failures"] += not out["ok"]
            loop["iterations"].append(out["iterations"])
            status = out.get("status", "ok" if out["ok"] else "failed")
            loop["statuses"][status] = loop["statuses"].get(status, 0) + 1
            applied = loop["plant"].command(out["control"])
            pose = loop["plant"].step(state[:4])
            loop["state"] = np.r_[pose, applied]
            loop["car"] = dataclasses.replace(car, x=car.x + car.speed * DT)
            loop["gap"] = min(loop["gap"], float(np.hypot(loop["car"].x - pose[0], loop["car"].y - pose[1])) - half_lengths)
        if progress is not None:
            progress(k + 1, steps)
    rows = []
    for loop in loops:
        peer = loop["peer"]
        row = {"name": peer.name, **_summary(loop["times"]), "steps": len(loop["times"]), "failures": loop["failures"],
               "statuses": loop["statuses"], "max_iterations": int(max(loop["iterations"])),
               "final_state": {k: float(v) for k, v in zip(("x", "y", "heading", "speed", "accel", "steer"),
                                                            loop["state"])},
               "min_gap_m": loop["gap"]}
        if loop["solver"]:
            row["solver"] = _summary(loop["solver"])
        rows.append(row)
    project = next(r for r in rows if r["name"].startswith("project rti"))
    for row in rows:
        row["over_project"] = row["median_ms"] / project["median_ms"]
        row["p99_over_project"] = row["p99_ms"] / project["p99_ms"]
    plain = next((r for r in rows if r["name"] == "plain rti"), None)
    ratios = {}
    if plain is not None:
        ratios["project_solver_over_plain_rti"] = project["solver"]["median_ms"] / plain["solver"]["median_ms"]
        ratios["project_step_over_plain_rti"] = project["median_ms"] / plain["median_ms"]
    for name in ("casadi+ipopt", "do-mpc"):
        other = next((r for r in rows if r["name"] == name), None)
        if other is not None:
            ratios[f"{name}_over_project"] = other["median_ms"] / project["median_ms"]
    return {"scene": {"horizon": HORIZON, "dt": DT, "steps": steps, "ego_speed": EGO_SPEED, "car_gap": CAR_GAP,
                      "car_speed": CAR_SPEED, "road": "Road.straight(lanes=1)",
                      "risk": f"{RISK_PEAK:g}*exp(-(dx^2/{RISK_ALONG:g} + dy^2/{RISK_ACROSS:g}))"},
            "controllers": rows, "ratios": ratios, "do_mpc_missing": missing}


def print_peers(result: dict) -> None:
    s = result["scene"]
    print(f"peers, side by side in one process: {s['steps']}-step closed loops interleaved, N = {s['horizon']}, "
          f"dt = {s['dt']:g} s, ego {s['ego_speed']:g} m/s, one car {s['car_gap']:g} m ahead at {s['car_speed']:g} m/s "
          f"on {s['road']}; risk {s['risk']}")
    print(f"{'controller':<20}{'median ms':>10}{'p99 ms':>8}{'/project':>9}{'solver ms':>10}{'/project':>9}"
          f"{'fails':>6}{'max it':>7}{'final x':>9}{'final v':>8}{'final y':>8}{'min gap m':>10}")
    project = next(r for r in result["controllers"] if r["name"].startswith("project rti"))
    for r in result["controllers"]:
        solver = r.get("solver")
        cells = (f"{solver['median_ms']:>10.2f}{solver['median_ms'] / project['solver']['median_ms']:>9.2f}"
                 if solver else f"{'—':>10}{'':>9}")
        f = r["final_state"]
        print(f"{r['name']:<20}{r['median_ms']:>10.2f}{r['p99_ms']:>8.2f}{r['over_project']:>9.2f}{cells}"
              f"{r['failures']:>6}{r['max_iterations']:>7}{f['x']:>9.2f}{f['speed']:>8.2f}{f['y']:>8.2f}"
              f"{r['min_gap_m']:>10.2f}")
    if result["do_mpc_missing"]:
        print(f"{'do-mpc':<20}{result['do_mpc_missing']}")
    ratios = result["ratios"]
    if ratios:
        print("ratios (medians): " + ", ".join(f"{k.replace('_', ' ')} {v:.2f}" for k, v in ratios.items()))


__all__ = ["ReferenceOCP", "IpoptPeer", "RTIPeer", "DoMPCPeer", "ProjectPeer", "peers_latency", "print_peers", "scene"]

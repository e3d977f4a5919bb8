"""How the motor network runs: fast (all primitives batched in one compiled kernel) or with
``nengo.Simulator`` as the reference.

The network is built by Nengo's own builder: encoders, gains, biases, decoders and the initial
neuron voltages all come from ``nengo.builder.Model``. ``FastExecutor`` then steps it with the
same equations as ``nengo.Simulator`` — the LIF update of ``nengo.LIF.step`` and the zero-order
hold low-pass of ``nengo.Lowpass`` — in Nengo's order:

  1. input current J = bias + scaled_encoders · x (- k · inhibition for the g populations),
     where x are the synapse states written at the end of the previous step;
  2. LIF update of every neuron -> spikes (amplitude 1/dt);
  3. decoded values = decoders · spikes;
  4. synapse update x <- a x + b · (decoded value or node input), seen from the next step.

It differs from Nengo only in the order of floating-point additions inside the dot products, so
the spike trains are identical until a neuron sits within ~1e-15 of its threshold; from then on
the two are two samples of the same noisy network (tests/test_motor_executor.py bounds that).

Why compiled: Nengo's reference simulator pays Python overhead per operator and step (it runs
this 7,800-neuron network at ~0.6 ms per 1 ms step here); one numba call per control tick runs
all ten 1 ms steps of all primitives (see ``make bench``).
"""

from __future__ import annotations

import nengo
import numpy as np
from nengo.builder import Model
from numba import njit

from .network import GATED, POPULATIONS, MotorNetwork

POPS = POPULATIONS


def build_model(mn: MotorNetwork, dt: float) -> Model:
    """Nengo's builder on the described network (no simulator)."""
    model = Model(dt=dt)
    model.build(mn.net)
    return model


Parameters = dict[str, np.ndarray]  # what the fast executor takes from the built model, per primitive


def built_parameters(mn: MotorNetwork, model: Model) -> Parameters:
    """The arrays the fast executor needs from Nengo's built model, each stacked over the
    primitives (first axis): encoders, biases, initial voltages, decoders, weights."""
    prims = mn.primitives
    out: Parameters = {}
    for name in POPS:
        ens = [p.population(name) for p in prims]
        out[f"enc.{name}"] = np.stack([model.params[e].scaled_encoders for e in ens])
        out[f"bias.{name}"] = np.stack([model.params[e].bias for e in ens])
        out[f"v0.{name}"] = np.stack([model.sig[e.neurons]["voltage"].initial_value for e in ens]).astype(np.float64)
        ref0 = np.stack([model.sig[e.neurons]["refractory_time"].initial_value for e in ens])
        if np.any(ref0 > 0):
            raise ValueError("the fast executor starts from neurons that are not refractory (Nengo's default)")
    # Inhibition weights per neuron: Nengo multiplies a connection into ``ens.neurons`` by the
    # neurons' gains when it runs (they are not in the built weights).
    for n in GATED:
        out[f"w_inh.{n}"] = np.stack([model.params[p.connections[f"inh_{p.population(n).label}"]].weights[:, 0]
                                      * model.params[p.population(n)].gain for p in prims])
    for key in (*(f"{g}_out" for g in GATED), "u_f", "f_plus", "f_minus", "f_lift"):
        out[f"dec.{key}"] = np.stack([model.params[p.connections[key]].weights for p in prims])
    out["k_e"] = np.array([float(model.params[p.connections["e_lift"]].weights.item()) for p in prims])
    return out


def _lowpass(tau: float, dt: float) -> tuple[float, float]:
    """(a, b) of Nengo's zero-order-hold low-pass x <- a x + b u for time constant ``tau``."""
    a, b, c, _d = nengo.Lowpass(tau)._get_ss(dt)
    return float(a.item()), float(c.item() * b.item())


_JIT = {"cache": True, "error_model": "numpy"}  # numpy error model: no per-division checks, so loops vectorise


@njit(**_JIT)
def _lif(v: np.ndarray, rs: np.ndarray, q: np.ndarray, J: np.ndarray, spk: np.ndarray, cnt: np.ndarray,
         decay_full: float, n_refractory: float) -> None:  # pragma: no cover - compiled
    """nengo.LIF.step on one population row, branch-free and without transcendentals.

    Nengo keeps the refractory time r left and integrates a partial step of dt - r with the
    factor expm1(-(dt - r) / tau_rc). With tau_ref a whole number m of steps, a neuron that
    spiked with q = (J - v) / (J - 1) (Nengo: t_spike = dt + tau_rc * log1p(-(v - 1) / (J - 1))
    = dt + tau_rc ln q) is fully refractory for m - 1 steps and then integrates a partial step
    whose factor is exactly expm1(ln q) = q - 1. So the state is a step counter ``rs`` and ``q``:
    the same arithmetic up to rounding, without expm1/log1p (which were 3/4 of the run time)."""
    for i in range(v.size):
        st = rs[i]
        d = decay_full if st == 0.0 else (q[i] - 1.0 if st == 1.0 else 0.0)
        Ji = J[i]
        vi = v[i] - (Ji - v[i]) * d
        sp = vi > 1.0
        q[i] = (Ji - vi) / (Ji - 1.0) if sp else q[i]
        v[i] = 0.0 if sp else max(vi, 0.0)
        rs[i] = n_refractory if sp else max(st - 1.0, 0.0)
        x = 1.0 if sp else 0.0
        spk[i] = x
        cnt[i] += x


@njit(cache=True, error_model="numpy", fastmath={"reassoc"})
def _decode(dec: np.ndarray, spk: np.ndarray, j: int) -> float:  # pragma: no cover - compiled
    """sum_i dec[j, i] * spk[i] (reassociated so it vectorises; the order of a sum is all that differs)."""
    acc = 0.0
    for i in range(spk.size):
        acc += dec[j, i] * spk[i]
    return acc


@njit(**_JIT)
def _silent(v: np.ndarray, rs: np.ndarray) -> bool:  # pragma: no cover - compiled
    for i in range(v.size):  # noqa: SIM110 - numba compiles loops, not generators
        if v[i] != 0.0 or rs[i] != 0.0:
            return False
    return True


@njit(**_JIT)
def _gated(v, rs, q, J, spk, cnt, enc, bias, w_inh, x, inh, dec, d_o, decay_full, n_refractory) -> bool:  # pragma: no cover
    """One step of a gated 1-D population (row views); adds its decoded output to ``d_o``.
    Returns whether it is silent (every neuron at rest) afterwards.

    An inhibited population whose neurons are all at rest stays at rest while no input current
    can be positive: the caller skips it then (exact: Nengo would compute v = 0 again)."""
    for i in range(v.size):
        J[i] = bias[i] + enc[i, 0] * x + w_inh[i] * inh
    _lif(v, rs, q, J, spk, cnt, decay_full, n_refractory)
    for j in range(4):
        d_o[j] += _decode(dec, spk, j)
    return _silent(v, rs)


@njit(**_JIT)
def _run(steps, dt, decay_full, n_refractory, syn_a, syn_b,
         enc_u, bias_u, v_u, r_u, q_u, cnt_u, J_u, s_u,
         enc_f, bias_f, v_f, r_f, q_f, cnt_f, J_f, s_f,
         g_enc, g_bias, g_v, g_r, g_q, g_cnt, g_J, g_s, g_w, g_bound, g_silent, g_dec,
         dec_uf, dec_fp, dec_fm, dec_fl,
         x_u, x_f, x_g, x_inh, y_out, y_lift, y_seen, u_in, inh_in, s_in, e_in, k_e, lift_a, lift_b):  # pragma: no cover - compiled
    """``steps`` 1 ms steps of all primitives. The gated populations (plus, minus, lift) are
    stacked on the leading axis of the g_* arrays; x_g holds their input states: plus from f,
    plus from s, minus from f, minus from s, lift from f, lift from the elevate input (Nengo keeps
    one per connection). The lift's output has its own synapse per primitive (``lift_a``,
    ``lift_b``; y_lift), the fore-aft squares' share ``syn_a``, ``syn_b`` (y_out)."""
    n_prim = v_u.shape[0]
    inv_dt = 1.0 / dt
    d_o = np.zeros(4)
    d_lo = np.zeros(4)
    for _ in range(steps):
        for p in range(n_prim):
            # currents from last step's synapse states, then the neurons
            for i in range(v_u.shape[1]):
                J_u[p, i] = bias_u[p, i] + enc_u[p, i, 0] * x_u[p, 0]
            _lif(v_u[p], r_u[p], q_u[p], J_u[p], s_u[p], cnt_u[p], decay_full, n_refractory)
            for i in range(v_f.shape[1]):
                J_f[p, i] = bias_f[p, i] + (enc_f[p, i, 0] * x_f[p, 0] + enc_f[p, i, 1] * x_f[p, 1])
            _lif(v_f[p], r_f[p], q_f[p], J_f[p], s_f[p], cnt_f[p], decay_full, n_refractory)
            inh = x_inh[p]
            for j in range(4):
                d_o[j] = 0.0
                d_lo[j] = 0.0
            xs = (x_g[p, 0] + x_g[p, 1], x_g[p, 2] + x_g[p, 3], x_g[p, 4] + x_g[p, 5])
            for g in range(3):
                x = xs[g]
                if not (g_silent[g, p] and g_bound[g, p, 0] + g_bound[g, p, 1] * abs(x) + g_bound[g, p, 2] * inh < 0.0):
                    g_silent[g, p] = _gated(g_v[g, p], g_r[g, p], g_q[g, p], g_J[g, p], g_s[g, p], g_cnt[g, p],
                                            g_enc[g, p], g_bias[g, p], g_w[g, p], x, inh, g_dec[g, p],
                                            d_lo if g == 2 else d_o, decay_full, n_refractory)
            d_f0 = _decode(dec_uf[p], s_u[p], 0)
            d_f1 = _decode(dec_uf[p], s_u[p], 1)
            d_p = _decode(dec_fp[p], s_f[p], 0)
            d_m = _decode(dec_fm[p], s_f[p], 0)
            d_l = _decode(dec_fl[p], s_f[p], 0)
            # synapse updates: seen by the currents of the next step
            x_u[p, 0] = syn_a * x_u[p, 0] + syn_b * u_in[p]
            x_f[p, 0] = syn_a * x_f[p, 0] + syn_b * (d_f0 * inv_dt)
            x_f[p, 1] = syn_a * x_f[p, 1] + syn_b * (d_f1 * inv_dt)
            x_g[p, 0] = syn_a * x_g[p, 0] + syn_b * (d_p * inv_dt)
            x_g[p, 1] = syn_a * x_g[p, 1] + syn_b * (0.5 * s_in[p])
            x_g[p, 2] = syn_a * x_g[p, 2] + syn_b * (d_m * inv_dt)
            x_g[p, 3] = syn_a * x_g[p, 3] + syn_b * (-0.5 * s_in[p])
            x_g[p, 4] = syn_a * x_g[p, 4] + syn_b * (d_l * inv_dt)
            x_g[p, 5] = syn_a * x_g[p, 5] + syn_b * (k_e[p] * e_in[p])
            x_inh[p] = syn_a * x_inh[p] + syn_b * inh_in[p]
            for j in range(4):
                y_seen[p, j] = y_out[p, j] + y_lift[p, j]  # what the goal-out node reads this step (as in Nengo)
                y_out[p, j] = syn_a * y_out[p, j] + syn_b * (d_o[j] * inv_dt)
                y_lift[p, j] = lift_a[p] * y_lift[p, j] + lift_b[p] * (d_lo[j] * inv_dt)


class FastExecutor:
    """Runs a ``MotorNetwork`` as built by Nengo, all primitives in one compiled kernel."""

    def __init__(self, mn: MotorNetwork, dt: float, tau_rc: float, tau_ref: float, synapse: float,
                 model: Model | None = None, params: Parameters | None = None) -> None:
        """``params`` (``built_parameters``, or the cache's copy of them) or ``model`` (Nengo's
        build of ``mn``); with neither, the network is built here. Each primitive's lift output
        has the synapse ``mn`` describes for it (``Primitive.lift_synapse``)."""
        self.mn = mn
        self.dt, self.tau_rc, self.tau_ref = dt, tau_rc, tau_ref
        if params is None:
            params = built_parameters(mn, model or build_model(mn, dt))
        self.P = len(mn.primitives)
        self.syn_a, self.syn_b = _lowpass(synapse, dt)
        lift = [_lowpass(p.lift_synapse, dt) for p in mn.primitives]
        self.lift_a = np.array([a for a, _b in lift])
        self.lift_b = np.array([b for _a, b in lift])
        m = tau_ref / dt
        if abs(m - round(m)) > 1e-9 or round(m) < 1:
            raise ValueError(f"the fast executor needs tau_ref a whole number of steps (tau_ref {tau_ref}, dt {dt})")
        self.n_refractory = float(round(m))  # a spike step leaves m - 1 full steps and one partial step
        self.decay_full = float(np.expm1(-dt / tau_rc))
        self.enc, self.bias, self.v, self.rs, self.q, self.counts = {}, {}, {}, {}, {}, {}
        for name in POPS:
            self.enc[name] = np.ascontiguousarray(params[f"enc.{name}"])
            self.bias[name] = np.ascontiguousarray(params[f"bias.{name}"])
            self.v[name] = np.array(params[f"v0.{name}"], dtype=np.float64)  # a copy: the state changes
            self.rs[name] = np.zeros(self.v[name].shape)  # refractory steps left (a float: the loop vectorises)
            self.q[name] = np.ones(self.v[name].shape)
            self.counts[name] = np.zeros(self.v[name].shape)
        self._J = {n: np.zeros(v.shape) for n, v in self.v.items()}
        self._spk = {n: np.zeros(v.shape) for n, v in self.v.items()}

        sizes = {self.v[g].shape[1] for g in GATED}
        if len(sizes) != 1:
            raise ValueError("the fast executor stacks the gated populations: give them one size")
        w_inh = {n: params[f"w_inh.{n}"] for n in GATED}

        def gated(arrs: dict[str, np.ndarray]) -> np.ndarray:
            return np.ascontiguousarray(np.stack([arrs[g] for g in GATED]))

        # The gated populations live stacked (3, P, n); the dicts above become views of them.
        self.g_enc, self.g_bias = gated(self.enc), gated(self.bias)
        self.g_v, self.g_rs, self.g_q, self.g_cnt = gated(self.v), gated(self.rs), gated(self.q), gated(self.counts)
        self.g_J, self.g_spk, self.g_w = gated(self._J), gated(self._spk), gated(w_inh)
        for k, g in enumerate(GATED):
            self.v[g], self.rs[g], self.q[g], self.counts[g] = self.g_v[k], self.g_rs[k], self.g_q[k], self.g_cnt[k]
        # A bound on any neuron's current per population: [max bias, max |encoder|, max inhibition weight].
        self.g_bound = np.ascontiguousarray(np.stack([np.stack(
            [self.bias[g].max(axis=1), np.abs(self.enc[g][:, :, 0]).max(axis=1), w_inh[g].max(axis=1)], axis=1)
            for g in GATED]))
        self.g_silent = np.zeros((len(GATED), self.P), dtype=np.bool_)
        self.g_dec = np.ascontiguousarray(np.stack([params[f"dec.{g}_out"] for g in GATED]))
        self.dec = {k: np.ascontiguousarray(params[f"dec.{k}"]) for k in ("u_f", "f_plus", "f_minus", "f_lift")}
        self.x_u = np.zeros((self.P, 1))
        self.x_f = np.zeros((self.P, 2))
        self.x_g = np.zeros((self.P, 6))
        self.k_e = np.array(params["k_e"], dtype=np.float64)
        self.x_inh = np.zeros(self.P)
        self.y_out = np.zeros((self.P, 4))
        self.y_lift = np.zeros((self.P, 4))
        self.y_seen = np.zeros((self.P, 4))
        self.leg_of = np.repeat(np.arange(len(mn.legs)), 2)
        self._s = np.zeros(self.P)

    @property
    def n_neurons(self) -> int:
        return sum(v.size for v in self.v.values())

    def run(self, steps: int) -> np.ndarray:
        """Run ``steps`` steps with the current inputs; the goal-out per leg (L, 4), relative to
        the standing pose."""
        mn = self.mn
        np.take(mn.step_width, self.leg_of, out=self._s)
        e, bi, v, r, q, c, d = self.enc, self.bias, self.v, self.rs, self.q, self.counts, self.dec
        _run(steps, self.dt, self.decay_full, self.n_refractory, self.syn_a, self.syn_b,
             e["u"], bi["u"], v["u"], r["u"], q["u"], c["u"], self._J["u"], self._spk["u"],
             e["f"], bi["f"], v["f"], r["f"], q["f"], c["f"], self._J["f"], self._spk["f"],
             self.g_enc, self.g_bias, self.g_v, self.g_rs, self.g_q, self.g_cnt, self.g_J, self.g_spk, self.g_w,
             self.g_bound, self.g_silent, self.g_dec,
             d["u_f"], d["f_plus"], d["f_minus"], d["f_lift"],
             self.x_u, self.x_f, self.x_g, self.x_inh, self.y_out, self.y_lift, self.y_seen,
             np.ascontiguousarray(mn.u, dtype=np.float64), np.ascontiguousarray(mn.inhibition, dtype=np.float64), self._s,
             np.ascontiguousarray(mn.elevate, dtype=np.float64), self.k_e, self.lift_a, self.lift_b)
        return self.goal_out()

    def goal_out(self) -> np.ndarray:
        """Sum of both primitives' decoded commands per leg, as the goal-out node sees it."""
        return self.y_seen.reshape(len(self.mn.legs), 2, 4).sum(axis=1)

    def take_counts(self) -> dict[str, np.ndarray]:
        """Spike counts per population since the last call, (P, n) each; resets them."""
        out = {n: c.astype(np.int64) for n, c in self.counts.items()}
        for c in self.counts.values():
            c[:] = 0
        return out


class NengoExecutor:
    """The reference: ``nengo.Simulator`` on the same network (``motor.backend = "nengo"``)."""

    def __init__(self, mn: MotorNetwork, dt: float) -> None:
        self.mn = mn
        with mn.net:
            self._probes = [nengo.Probe(n, synapse=None) for n in mn.goal_out]
            self._spike_probes = {name: [nengo.Probe(p.population(name).neurons, synapse=None) for p in mn.primitives]
                                  for name in POPS}
        self.sim = nengo.Simulator(mn.net, dt=dt, progress_bar=False, optimize=True)
        self.dt = dt

    @property
    def n_neurons(self) -> int:
        return sum(p.population(n).n_neurons for p in self.mn.primitives for n in POPS)

    def run(self, steps: int) -> np.ndarray:
        self.sim.run_steps(steps)
        return self.goal_out()

    def goal_out(self) -> np.ndarray:
        return np.stack([self.sim.data[p][-1] for p in self._probes])

    def take_counts(self) -> dict[str, np.ndarray]:
        out = {name: np.stack([(self.sim.data[p] > 0).sum(axis=0) for p in probes])
               for name, probes in self._spike_probes.items()}
        self.sim.clear_probes()
        return out

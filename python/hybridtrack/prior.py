"""The motion prior of Section IV: VQPCA (vector quantisation + local PCA) with HMM transitions
between the regions, learned by EM.

Notation (the paper's, shapes with ``M`` regions, ``n`` modelled entries, ``m`` subspace dims):

* ``r_i`` :attr:`VQPCAPrior.centers_` ``(M, n)``, ``Sigma_i`` :attr:`covariances_` ``(M, n, n)``,
  ``P_i`` :attr:`bases_` ``(M, n, m)`` (columns ``e_1..e_m``), ``Lambda_i = P_i^T Sigma_i P_i``
  :attr:`subspace_cov_` ``(M, m, m)``, ``a_ij`` :attr:`transmat_` ``(M, M)``, ``pi_j``
  :attr:`startprob_` ``(M,)``; :attr:`region_weights_` ``(M,)`` the share of training frames
  assigned to each region.

**Which entries are modelled.** By default the 21 articulation entries plus the torso's tilt
(``torso_rx``, ``torso_ry``), that is, everything but :data:`hybridtrack.body.GLOBAL_DOFS`
(pelvis position and heading). A training set covers the ways a person bends, not every place
on the floor or every direction they may face; modelling those would tie the prior to the
training take's path. The tracker keeps position and heading from its own dynamics (the
``template`` of :meth:`VQPCAPrior.reconstruct`). The paper's 27-D input (HumanEva) likewise
is joint angles; its global terms are not learned from ~100 frames.

**EM** (Section IV): initialisation (random centres from the data, ``Sigma_i = I``,
``a_ij = 1/M``; as every direction is an eigenvector of ``I``, the first partition is by plain
distance to the centres); E-step: scaled forward-backward with ``b_j = N(x; r_j, Sigma_j)``
(Eqs. 1-7); M-step: partition by reconstruction distance (Eqs. 8-10), centroids and covariances
(Eqs. 12-13) with ``reg * I`` added so that a region of few frames is never singular, bases
(Eq. 14), transitions (Eqs. 15-17). An empty region is re-seeded at the worst-reconstructed frame.

**The objective that never worsens** is the average reconstruction error
``E = 1/T sum_t min_i d(x_t, r_i)`` (Eq. 9). Partitioning minimises it for fixed centres and
bases; for a fixed partition, the mean and the leading eigenvectors minimise each region's
residual (PCA; adding ``reg * I`` to ``Sigma_i`` leaves its eigenvectors unchanged); re-seeding
an empty region at a frame gives that frame error 0. So ``E`` is non-increasing, and EM stops
when its relative change is below ``tol`` (the paper's rule). The HMM log-likelihood is also
recorded, but it is not monotone here: the Gaussians ``b_j`` are refitted to a hard partition,
not by Baum-Welch.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .body import DOF_NAMES, GLOBAL_DOFS, N_DOF, BodyDimensions
from .errors import InputDataError, ModelFileError

#: Pose entries modelled by default: all but the global position and heading.
DEFAULT_DOFS: tuple[int, ...] = tuple(i for i in range(N_DOF) if i not in GLOBAL_DOFS)
FILE_FORMAT = "hybridtrack-vqpca-prior"
FILE_VERSION = 1


@dataclass
class ConvergenceMonitor:
    """EM history: ``history`` the average reconstruction error after each iteration (rad^2,
    Eq. 9), ``log_likelihood`` the HMM log-likelihood of the E-step, ``converged``."""

    tol: float
    max_iter: int
    history: list = field(default_factory=list)
    log_likelihood: list = field(default_factory=list)
    converged: bool = False

    @property
    def n_iter(self) -> int:
        return len(self.history)

    def report(self, error: float, loglik: float) -> None:
        if self.history:
            prev = self.history[-1]
            if abs(prev - error) <= self.tol * max(abs(prev), 1e-300):
                self.converged = True
        self.history.append(float(error))
        self.log_likelihood.append(float(loglik))


def _check_X(X, name="X") -> np.ndarray:
    X = np.asarray(X)
    if X.dtype.kind in "iub":
        X = X.astype(np.float64)
    if X.dtype.kind != "f":
        raise InputDataError(f"{name}: expected float poses, got dtype {X.dtype}")
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != N_DOF:
        raise InputDataError(f"{name}: expected poses of shape (T, {N_DOF}), got {X.shape}")
    if X.shape[0] == 0:
        raise InputDataError(f"{name}: no frames")
    if not np.all(np.isfinite(X)):
        raise InputDataError(f"{name}: contains NaN or infinite values")
    return X


def _check_lengths(lengths, T: int) -> list[int]:
    if lengths is None:
        return [T]
    lengths = [int(v) for v in np.asarray(lengths).reshape(-1)]
    if any(v <= 0 for v in lengths) or sum(lengths) != T:
        raise InputDataError(f"lengths: must be positive and add up to the {T} frames of X, got {lengths}")
    return lengths


def log_gaussian(Y: np.ndarray, centers: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """``log b_j(y_t) = log N(y_t; r_j, Sigma_j)``: ``(T, M)`` for ``Y (T, n)``."""
    T, n = Y.shape
    out = np.empty((T, centers.shape[0]))
    for j, (r, S) in enumerate(zip(centers, covariances)):
        L = np.linalg.cholesky(S)
        d = np.linalg.solve(L, (Y - r).T)  # (n, T)
        out[:, j] = -0.5 * np.sum(d * d, axis=0) - np.sum(np.log(np.diag(L))) - 0.5 * n * np.log(2 * np.pi)
    return out


def forward_backward(log_b: np.ndarray, transmat: np.ndarray, startprob: np.ndarray):
    """Eqs. 1-7 and 15-16 for one sequence, scaled (Rabiner's normalised recursions): ``log_b
    (T, M)`` -> ``(gamma (T, M), xi_sum (M, M) = sum_t xi_t(i, j), log p(x_1:T))``.

    Each frame's ``b_j`` is divided by its largest value and each ``alpha_t`` by its sum
    ``c_t``; ``log p = sum_t (log c_t + max_j log b_j(x_t))``. ``transmat`` must be strictly
    positive wherever a path is needed (the learner's pseudocount sees to that)."""
    T, M = log_b.shape
    shift = log_b.max(axis=1, keepdims=True)
    b = np.exp(log_b - shift)
    alpha = np.empty((T, M))
    beta = np.empty((T, M))
    c = np.empty(T)
    # Eq. 3: alpha_1(j) = pi_j b_j(x_1)
    a = startprob * b[0]
    c[0] = a.sum()
    alpha[0] = a / c[0]
    for t in range(1, T):
        # Eq. 2: alpha_t(j) = b_j(x_t) sum_i alpha_{t-1}(i) a_ij
        a = b[t] * (alpha[t - 1] @ transmat)
        c[t] = a.sum()
        alpha[t] = a / c[t]
    # Eq. 6: beta_T(i) = 1
    beta[-1] = 1.0
    for t in range(T - 2, -1, -1):
        # Eq. 5: beta_t(i) = sum_j a_ij b_j(x_{t+1}) beta_{t+1}(j)  (scaled by c_{t+1})
        beta[t] = transmat @ (b[t + 1] * beta[t + 1]) / c[t + 1]
    log_p = float(np.sum(np.log(c)) + np.sum(shift))
    # Eq. 7: gamma_t(j) = alpha_t(j) beta_t(j) / p(x_1:T)  (the scaled product is already normalised)
    gamma = alpha * beta
    xi_sum = np.zeros((M, M))
    if T > 1:
        # Eq. 16: xi_t(i, j) = alpha_t(i) a_ij b_j(x_{t+1}) beta_{t+1}(j) / p(x_1:T), summed over t
        xi_sum = transmat * (alpha[:-1].T @ (b[1:] * beta[1:] / c[1:, None]))
    return gamma, xi_sum, log_p


class VQPCAPrior:
    """VQPCA + HMM motion prior (Section IV), scikit-learn style.

    Parameters: ``n_regions`` (M), ``n_dims`` (m), ``max_iter``, ``tol`` (relative change of the
    average reconstruction error that stops EM), ``reg`` (added to each ``Sigma_i``'s diagonal,
    rad^2), ``random_state`` (seed or ``numpy.random.Generator``), ``dofs`` (modelled pose
    entries; default :data:`DEFAULT_DOFS`), ``transition_pseudocount`` (added to every
    ``sum_t xi_t(i, j)`` so that a row of a region never visited is uniform, and rows sum to 1).
    """

    def __init__(self, n_regions: int = 20, n_dims: int = 3, max_iter: int = 100, tol: float = 1e-4,
                 reg: float = 1e-4, random_state=None, dofs=None, transition_pseudocount: float = 1e-3):
        self.n_regions = n_regions
        self.n_dims = n_dims
        self.max_iter = max_iter
        self.tol = tol
        self.reg = reg
        self.random_state = random_state
        self.dofs = dofs
        self.transition_pseudocount = transition_pseudocount
        self.body: BodyDimensions | None = None
        self.clip_names: list[str] = []
        #: The frame rate of the training clips (Hz), so that a take at another rate gets one
        #: frame's worth of steps (:mod:`hybridtrack.rate`); ``None``: not known.
        self.fps: float | None = None

    _PARAMS = ("n_regions", "n_dims", "max_iter", "tol", "reg", "random_state", "dofs", "transition_pseudocount")

    def get_params(self, deep: bool = True) -> dict:
        """The hyperparameters (scikit-learn convention)."""
        return {k: getattr(self, k) for k in self._PARAMS}

    def set_params(self, **params) -> "VQPCAPrior":
        for k, v in params.items():
            if k not in self._PARAMS:
                raise InputDataError(f"VQPCAPrior has no parameter {k!r} (parameters: {', '.join(self._PARAMS)})")
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        return f"VQPCAPrior(n_regions={self.n_regions}, n_dims={self.n_dims}, random_state={self.random_state!r})"

    # -- parameter checks ---------------------------------------------------------------------
    def _validate(self, T: int) -> tuple[int, ...]:
        dofs = DEFAULT_DOFS if self.dofs is None else tuple(int(d) for d in self.dofs)
        if not dofs or len(set(dofs)) != len(dofs) or not all(0 <= d < N_DOF for d in dofs):
            raise InputDataError(f"dofs: distinct pose indices in 0..{N_DOF - 1} expected, got {self.dofs!r}")
        n = len(dofs)
        M, m = self.n_regions, self.n_dims
        if isinstance(M, bool) or not isinstance(M, (int, np.integer)) or M < 1:
            raise InputDataError(f"n_regions: a whole number >= 1 expected, got {M!r}")
        if M > T:
            raise InputDataError(f"n_regions: {M} regions need at least {M} training frames, got {T}")
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 1 <= m <= n:
            raise InputDataError(f"n_dims: a whole number in 1..{n} (the modelled entries) expected, got {m!r}")
        if not (isinstance(self.max_iter, (int, np.integer)) and self.max_iter >= 1):
            raise InputDataError(f"max_iter: a whole number >= 1 expected, got {self.max_iter!r}")
        if not (self.tol >= 0 and self.reg > 0 and self.transition_pseudocount > 0):
            raise InputDataError("tol must be >= 0, reg and transition_pseudocount > 0")
        return dofs

    def _check_fitted(self):
        if not hasattr(self, "centers_"):
            raise InputDataError("this VQPCAPrior is not fitted yet: call fit(X) or VQPCAPrior.load(path)")

    # -- the reconstruction distance (Eqs. 8-10) -------------------------------------------------
    @staticmethod
    def _distances(Y: np.ndarray, centers: np.ndarray, bases: np.ndarray) -> np.ndarray:
        """``d(y_t, r_i)`` ``(T, M)``: squared residual after projecting onto the subspace."""
        out = np.empty((Y.shape[0], centers.shape[0]))
        for i in range(centers.shape[0]):
            D = Y - centers[i]
            Z = D @ bases[i]
            # Eqs. 9-10: ||y - r - P z||^2 = (y - r)^T T T^T (y - r), T the trailing eigenvectors
            out[:, i] = np.sum(D * D, axis=1) - np.sum(Z * Z, axis=1)
        return np.maximum(out, 0.0)

    def _update_region(self, Yi: np.ndarray, n: int, m: int):
        # Eq. 12: r_i = mean of the region
        r = Yi.mean(axis=0)
        D = Yi - r
        # Eq. 13 (regularised): Sigma_i = 1/N_i sum (x - r)(x - r)^T + reg I
        S = D.T @ D / len(Yi) + self.reg * np.eye(n)
        w, V = np.linalg.eigh(S)
        order = np.argsort(w)[::-1]
        # Eq. 14: P_i = the m leading eigenvectors
        P = V[:, order[:m]]
        return r, S, P

    # -- learning -------------------------------------------------------------------------------
    def fit(self, X, lengths=None, *, body: BodyDimensions | None = None, names=None,
            fps: float | None = None) -> "VQPCAPrior":
        """Learn from poses ``X (T, 25)`` (several sequences end to end, ``lengths`` their frame
        counts). ``body``, ``names`` (the training clips) and ``fps`` (their frame rate) are
        stored with the model."""
        if fps is not None and not (np.isfinite(fps) and fps > 0):
            raise InputDataError(f"fps: the training clips' frame rate must be a positive number, got {fps}")
        X = _check_X(X)
        T = X.shape[0]
        lengths = _check_lengths(lengths, T)
        dofs = self._validate(T)
        Y = X[:, dofs]
        n, M, m = Y.shape[1], int(self.n_regions), int(self.n_dims)
        rng = self.random_state if isinstance(self.random_state, np.random.Generator) \
            else np.random.default_rng(self.random_state)

        # Initialisation: centres from random frames (distinct poses where the data allow),
        # Sigma_i = I, a_ij equal (1/M per row: rows must sum to 1; the paper's 1/M^2 is the
        # same up to normalisation), pi_j equal.
        _, uniq = np.unique(np.round(Y, 12), axis=0, return_index=True)
        pool = uniq if len(uniq) >= M else np.arange(T)
        centers = Y[rng.choice(pool, size=M, replace=False)].copy()
        covs = np.tile(np.eye(n), (M, 1, 1))
        # Every direction is an eigenvector of Sigma_i = I, so no m of them is preferred: the
        # first partition uses no subspace (plain distance to the centres), rather than m
        # arbitrary axes, which would ignore those pose entries. Likewise for re-seeded regions.
        bases = np.zeros((M, n, m))
        transmat = np.full((M, M), 1.0 / M)
        startprob = np.full(M, 1.0 / M)
        monitor = ConvergenceMonitor(tol=float(self.tol), max_iter=int(self.max_iter))
        bounds = np.cumsum([0] + lengths)

        for _ in range(int(self.max_iter)):
            # E-step (Eqs. 1-7, 15-16)
            gamma, xi, loglik = self._e_step(Y, bounds, centers, covs, transmat, startprob)
            # M-step: transitions, Eq. 17: a_ij = sum_t xi_t(i, j) / sum_t gamma_t(i)
            transmat = self._transitions(xi)
            # Partition by reconstruction distance, Eq. 8
            labels = np.argmin(self._distances(Y, centers, bases), axis=1)
            for i in range(M):
                members = np.flatnonzero(labels == i)
                if len(members) == 0:
                    continue
                centers[i], covs[i], bases[i] = self._update_region(Y[members], n, m)
            for i in range(M):
                if not np.any(labels == i):
                    # Re-seed an empty region at the frame reconstructed worst by the others.
                    d = np.min(self._distances(Y, centers, bases), axis=1)
                    k = int(np.argmax(d))
                    centers[i] = Y[k]
                    covs[i] = np.eye(n)
                    bases[i] = 0.0
                    labels[k] = i
            err = float(np.mean(np.min(self._distances(Y, centers, bases), axis=1)))
            monitor.report(err, loglik)
            if monitor.converged:
                break
        # A last E-step, so that a_ij belongs to the final regions' Gaussians.
        _, xi, _ = self._e_step(Y, bounds, centers, covs, transmat, startprob)
        transmat = self._transitions(xi)

        self.dofs_ = np.asarray(dofs, dtype=np.int64)
        self.centers_ = centers
        self.covariances_ = covs
        self.bases_ = bases
        # Lambda_i = P_i^T Sigma_i P_i
        self.subspace_cov_ = np.einsum("mni,mnk,mkj->mij", bases, covs, bases)
        self.transmat_ = transmat
        self.startprob_ = startprob
        # The share of training frames each region reconstructs best (Eq. 8), e.g. to rank the
        # regions' centres as starting poses.
        labels = np.argmin(self._distances(Y, centers, bases), axis=1)
        self.region_weights_ = np.bincount(labels, minlength=M) / T
        self.monitor_ = monitor
        self.n_features_in_ = N_DOF
        if body is not None:
            self.body = body
        if names is not None:
            self.clip_names = [str(v) for v in names]
        if fps is not None:
            self.fps = float(fps)
        return self

    def _e_step(self, Y, bounds, centers, covs, transmat, startprob):
        log_b = log_gaussian(Y, centers, covs)
        M = centers.shape[0]
        gamma = np.empty_like(log_b)
        xi = np.zeros((M, M))
        loglik = 0.0
        for a, b in zip(bounds[:-1], bounds[1:]):
            g, x, lp = forward_backward(log_b[a:b], transmat, startprob)
            gamma[a:b] = g
            xi += x
            loglik += lp
        return gamma, xi, loglik

    def _transitions(self, xi_sum: np.ndarray) -> np.ndarray:
        # Eq. 17 with a pseudocount c: (sum_t xi_t(i,j) + c) / (sum_t gamma_t(i) + M c); the
        # denominator equals the row sum of the numerator, since sum_j xi_t(i, j) = gamma_t(i).
        num = xi_sum + self.transition_pseudocount
        return num / num.sum(axis=1, keepdims=True)

    # -- using the model ------------------------------------------------------------------------
    def assign(self, X) -> np.ndarray:
        """Region of each pose ``X (T, 25)`` by reconstruction distance (Eqs. 8-10): ``(T,)``."""
        self._check_fitted()
        Y = _check_X(X)[:, self.dofs_]
        return np.argmin(self._distances(Y, self.centers_, self.bases_), axis=1)

    def _regions(self, regions, T: int) -> np.ndarray:
        r = np.asarray(regions)
        if r.ndim == 0:
            r = np.full(T, int(r))
        if r.shape != (T,) or r.dtype.kind not in "iu" or np.any(r < 0) or np.any(r >= self.centers_.shape[0]):
            raise InputDataError(f"regions: {T} whole numbers in 0..{self.centers_.shape[0] - 1} expected, got shape {r.shape}")
        return r.astype(np.int64)

    def encode(self, X, regions=None) -> np.ndarray:
        """Eq. 18: ``z = P_i^T (x - r_i)`` ``(T, m)`` in each pose's region (default
        :meth:`assign`)."""
        self._check_fitted()
        X = _check_X(X)
        regions = self.assign(X) if regions is None else self._regions(regions, X.shape[0])
        Y = X[:, self.dofs_]
        return np.einsum("tnm,tn->tm", self.bases_[regions], Y - self.centers_[regions])

    def reconstruct(self, z, regions, template=None) -> np.ndarray:
        """Eq. 19: ``x = r_i + P_i z`` as full poses ``(T, 25)``; entries not modelled come from
        ``template (T, 25)`` (or ``(25,)``), else zero."""
        self._check_fitted()
        z = np.asarray(z, dtype=np.float64)
        if z.ndim == 1:
            z = z[None, :]
        m = self.bases_.shape[2]
        if z.ndim != 2 or z.shape[1] != m or not np.all(np.isfinite(z)):
            raise InputDataError(f"z: finite values of shape (T, {m}) expected, got {z.shape}")
        T = z.shape[0]
        regions = self._regions(regions, T)
        if template is None:
            out = np.zeros((T, N_DOF))
        else:
            tpl = np.asarray(template, dtype=np.float64)
            out = np.array(np.broadcast_to(tpl, (T, N_DOF)) if tpl.shape in ((N_DOF,), (1, N_DOF)) else _check_X(tpl, "template"))
            if out.shape[0] != T:
                raise InputDataError(f"template: {T} poses expected, got {out.shape[0]}")
        out[:, self.dofs_] = self.centers_[regions] + np.einsum("tnm,tm->tn", self.bases_[regions], z)
        return out

    def reconstruction_error(self, X) -> float:
        """Average reconstruction error ``1/T sum_t min_i d(x_t, r_i)`` (Eq. 9), rad^2."""
        self._check_fitted()
        Y = _check_X(X)[:, self.dofs_]
        return float(np.mean(np.min(self._distances(Y, self.centers_, self.bases_), axis=1)))

    def score(self, X, lengths=None) -> float:
        """HMM log-likelihood of ``X`` under the model (forward algorithm)."""
        self._check_fitted()
        X = _check_X(X)
        bounds = np.cumsum([0] + _check_lengths(lengths, X.shape[0]))
        _, _, ll = self._e_step(X[:, self.dofs_], bounds, self.centers_, self.covariances_, self.transmat_, self.startprob_)
        return ll

    # -- sampling the next region and pose (the hybrid filter's step 3) ------------------------
    def sample_regions(self, s_prev, rng: np.random.Generator) -> np.ndarray:
        """Step 3a: a next region ``s_t (N,)`` for each previous region ``s_prev (N,)``, drawn
        from the transitions ``a_{s_prev, .}``."""
        # Eq. 24: p(s_t = q_j | s_{t-1} = q_i) = a_ij
        cum = np.cumsum(self.transmat_[s_prev], axis=1)
        return np.minimum((rng.random(len(s_prev))[:, None] > cum).sum(axis=1), len(self.centers_) - 1)

    def project(self, X: np.ndarray, regions: np.ndarray) -> np.ndarray:
        """Step 3b: poses ``X (N, 25)`` projected into the subspaces of ``regions (N,)``:
        ``z (N, m)``. Unchecked (the filter's own arrays); :meth:`encode` is the checked form."""
        # Eqs. 25 and 27: z_{t-1} = P^T (x_{t-1} - r)
        return np.einsum("nij,ni->nj", self.bases_[regions], X[:, self.dofs_] - self.centers_[regions])

    def sample_subspace(self, z: np.ndarray, regions: np.ndarray, rng: np.random.Generator,
                        scale: float = 1.0) -> np.ndarray:
        """Step 3c: ``z_t ~ N(z_{t-1}, scale * Lambda)`` in each particle's region: ``(N, m)``
        from ``z (N, m)``; the draw does not depend on the images (Eq. 23)."""
        Lam = self.subspace_cov_[regions]
        L = np.linalg.cholesky(Lam * scale + 1e-12 * np.eye(Lam.shape[-1]))
        return z + np.einsum("nij,nj->ni", L, rng.standard_normal(z.shape))

    def displace(self, X: np.ndarray, regions: np.ndarray, dz: np.ndarray) -> np.ndarray:
        """Poses ``X (N, 25)`` moved by ``dz (N, m)`` along their regions' bases: ``x + P dz``
        on the modelled entries, the rest unchanged (a new array)."""
        out = X.copy()
        out[:, self.dofs_] = X[:, self.dofs_] + np.einsum("nij,nj->ni", self.bases_[regions], dz)
        return out

    def typical_poses(self, n: int) -> np.ndarray:
        """Up to ``n`` region centres as poses ``(k, 25)`` (entries not modelled zero), the most
        visited regions first."""
        self._check_fitted()
        order = np.argsort(-np.asarray(getattr(self, "region_weights_", np.ones(len(self.centers_)))), kind="stable")
        X = np.zeros((len(self.centers_), N_DOF))
        X[:, self.dofs_] = self.centers_
        return X[order[:n]]

    # -- files ----------------------------------------------------------------------------------
    def save(self, path) -> None:
        """A versioned ``.npz`` (no pickles): the learned arrays, hyperparameters, EM history,
        the training skeleton's ``body`` and the training clip names."""
        self._check_fitted()
        meta = {
            "format": FILE_FORMAT, "version": FILE_VERSION,
            "params": {"n_regions": int(self.n_regions), "n_dims": int(self.n_dims), "max_iter": int(self.max_iter),
                       "tol": float(self.tol), "reg": float(self.reg),
                       "transition_pseudocount": float(self.transition_pseudocount)},
            "dof_names": [DOF_NAMES[i] for i in self.dofs_],
            "body": None if self.body is None else self.body.to_dict(),
            "clip_names": list(self.clip_names),
            "fps": None if getattr(self, "fps", None) is None else float(self.fps),
            "monitor": {"history": self.monitor_.history, "log_likelihood": self.monitor_.log_likelihood,
                        "converged": self.monitor_.converged, "tol": self.monitor_.tol, "max_iter": self.monitor_.max_iter},
        }
        path = Path(path)
        with open(path, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), dofs=self.dofs_, centers=self.centers_,
                     covariances=self.covariances_, bases=self.bases_, subspace_cov=self.subspace_cov_,
                     transmat=self.transmat_, startprob=self.startprob_, region_weights=self.region_weights_)

    @classmethod
    def load(cls, path) -> "VQPCAPrior":
        """Read a model written by :meth:`save`. Never unpickles: a file that is not an ``.npz``
        of numeric arrays is refused with a :class:`ModelFileError` naming it."""
        path = Path(path)
        arrays = _read_model_arrays(path)
        try:
            meta = json.loads(str(arrays["meta"]))
        except (KeyError, ValueError) as exc:
            raise ModelFileError(f"{path}: no readable metadata ({exc}); not a hybridtrack prior") from None
        if not isinstance(meta, dict) or meta.get("format") != FILE_FORMAT:
            got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
            raise ModelFileError(f"{path}: format {got!r}, expected {FILE_FORMAT!r}")
        if meta.get("version") != FILE_VERSION:
            raise ModelFileError(f"{path}: model file version {meta.get('version')!r}; this hybridtrack reads version "
                                 f"{FILE_VERSION}: retrain with `hybridtrack train`")
        names = ("dofs", "centers", "covariances", "bases", "subspace_cov", "transmat", "startprob", "region_weights")
        for k in names:
            if k not in arrays:
                raise ModelFileError(f"{path}: missing entry {k!r}")
            if arrays[k].dtype.kind not in ("iu" if k == "dofs" else "f") or arrays[k].ndim == 0:
                raise ModelFileError(f"{path}: array {k} has dtype {arrays[k].dtype} and shape {arrays[k].shape}, "
                                     f"expected {'whole numbers' if k == 'dofs' else 'floating point'}")
        dofs = arrays["dofs"].astype(np.int64)
        if dofs.ndim != 1 or dofs.size == 0 or np.any(dofs < 0) or np.any(dofs >= N_DOF) or len(set(dofs.tolist())) != dofs.size:
            raise ModelFileError(f"{path}: dofs {arrays['dofs'].tolist()!r} are not distinct pose indices 0..{N_DOF - 1}")
        try:
            p = meta["params"]
            obj = cls(n_regions=int(p["n_regions"]), n_dims=int(p["n_dims"]), max_iter=int(p["max_iter"]), tol=float(p["tol"]),
                      reg=float(p["reg"]), transition_pseudocount=float(p["transition_pseudocount"]),
                      dofs=tuple(int(d) for d in dofs))
            obj.dofs_ = dofs
            obj.centers_ = arrays["centers"]
            obj.covariances_ = arrays["covariances"]
            obj.bases_ = arrays["bases"]
            obj.subspace_cov_ = arrays["subspace_cov"]
            obj.transmat_ = arrays["transmat"]
            obj.startprob_ = arrays["startprob"]
            obj.region_weights_ = arrays["region_weights"]
            mon = meta["monitor"]
            obj.monitor_ = ConvergenceMonitor(tol=float(mon["tol"]), max_iter=int(mon["max_iter"]),
                                              history=[float(v) for v in mon["history"]],
                                              log_likelihood=[float(v) for v in mon["log_likelihood"]],
                                              converged=bool(mon["converged"]))
            obj.body = None if meta["body"] is None else BodyDimensions.from_dict(meta["body"], source=str(path))
            obj.clip_names = [str(c) for c in meta["clip_names"]]
            # Files written before the rate was recorded have none (not known).
            fps = meta.get("fps")
            obj.fps = None if fps is None else float(fps)
            if obj.fps is not None and not (np.isfinite(obj.fps) and obj.fps > 0):
                raise ModelFileError(f"{path}: fps {fps!r} is not a positive frame rate")
        except KeyError as exc:
            raise ModelFileError(f"{path}: missing entry {exc}") from None
        except (TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise ModelFileError(f"{path}: malformed metadata ({type(exc).__name__}: {exc})") from None
        if obj.centers_.ndim != 2 or obj.bases_.ndim != 3:
            raise ModelFileError(f"{path}: centers must be (M, n) and bases (M, n, m), got {obj.centers_.shape}, {obj.bases_.shape}")
        M, n, m = obj.centers_.shape[0], len(obj.dofs_), obj.bases_.shape[-1]
        shapes = {"centers": (M, n), "covariances": (M, n, n), "bases": (M, n, m), "subspace_cov": (M, m, m),
                  "transmat": (M, M), "startprob": (M,), "region_weights": (M,)}
        for k, shp in shapes.items():
            if arrays[k].shape != shp or not np.all(np.isfinite(arrays[k])) or np.abs(arrays[k]).max(initial=0.0) > 1e6:
                raise ModelFileError(f"{path}: array {k} has shape {arrays[k].shape}, expected {shp} "
                                     "(finite, magnitudes up to 1e6: radians and their squares)")
        if M < 1 or m < 1:
            raise ModelFileError(f"{path}: {M} regions of {m} dimensions; a model has at least one of each")
        for k, rows in (("transmat", obj.transmat_), ("startprob", obj.startprob_[None]), ("region_weights", obj.region_weights_[None])):
            if np.any(rows < 0) or np.any(np.abs(rows.sum(axis=1) - 1.0) > 1e-6):
                raise ModelFileError(f"{path}: {k} must hold probabilities (>= 0, each row summing to 1)")
        for k in ("covariances", "subspace_cov"):
            S = arrays[k]
            if np.any(np.abs(S - np.swapaxes(S, 1, 2)) > 1e-9 * (1.0 + np.abs(S).max())) or np.any(np.linalg.eigvalsh(S) <= 0):
                raise ModelFileError(f"{path}: {k} must be symmetric positive definite matrices")
        obj.n_features_in_ = N_DOF
        return obj


def _read_model_arrays(path: Path) -> dict:
    """The arrays of the ``.npz`` at ``path``, with ``allow_pickle=False``: a text file, a
    pickle or a damaged archive is a :class:`ModelFileError` that says what the file is."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
    except FileNotFoundError:
        raise ModelFileError(f"{path}: model file not found") from None
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read the model file ({exc})") from None
    if not head.startswith(b"PK\x03\x04"):
        what = "an empty file" if not head else (
            "a text file" if all(32 <= b < 127 or b in (9, 10, 13) for b in head) else "not a zip archive")
        raise ModelFileError(f"{path}: {what}, not a readable model: a model is the .npz archive that "
                             f"'hybridtrack train' writes (make one with 'hybridtrack train MOTION --out model.npz')")
    try:
        # np.load on a path leaves the file open when the archive is damaged: own the handle.
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    except ValueError as exc:
        if "pickle" in str(exc):
            raise ModelFileError(f"{path}: holds Python objects, not numeric arrays; a model is never unpickled "
                                 "(retrain with 'hybridtrack train')") from None
        raise ModelFileError(f"{path}: damaged model archive ({exc})") from None
    except Exception as exc:  # BadZipFile, EOFError, zlib.error, OSError: all mean a damaged archive
        raise ModelFileError(f"{path}: damaged model archive ({type(exc).__name__}: {exc})") from None


def select_n_regions(X, candidates=(5, 10, 20, 40, 80), *, threshold: float | None = None, lengths=None,
                     elbow_fraction: float = 0.1, **prior_kwargs) -> tuple[int, dict]:
    """The Fig 4 criterion: fit a prior for each ``M`` in ``candidates`` and return
    ``(M, {M: average reconstruction error})``. With ``threshold``, the smallest ``M`` whose
    training error is at most ``threshold`` (the paper's ``delta``; the largest candidate if
    none is); else the elbow: the smallest ``M`` within ``elbow_fraction`` of the whole drop
    (``err(M) - min <= elbow_fraction * (max - min)``)."""
    candidates = sorted(int(c) for c in candidates)
    if not candidates:
        raise InputDataError("select_n_regions: no candidate numbers of regions")
    errors = {}
    for M in candidates:
        errors[M] = VQPCAPrior(n_regions=M, **prior_kwargs).fit(X, lengths).reconstruction_error(X)
    if threshold is not None:
        ok = [M for M in candidates if errors[M] <= threshold]
        return (ok[0] if ok else candidates[-1]), errors
    lo, hi = min(errors.values()), max(errors.values())
    ok = [M for M in candidates if errors[M] - lo <= elbow_fraction * (hi - lo)]
    return ok[0], errors


__all__ = ["VQPCAPrior", "ConvergenceMonitor", "select_n_regions", "forward_backward", "log_gaussian", "DEFAULT_DOFS"]

"""The one-vs-rest decision values of a fitted scikit-learn SVC, in whole-array NumPy.

``SVC.decision_function`` hands the fitted arrays to libsvm on every call, which rebuilds
its model from them before it evaluates a kernel: 3.9 ms for a frame's eight clusters with
the shipped model (713 support vectors, 192 features), where the arithmetic is one
(n, 713) kernel matrix and a product with the dual coefficients, and this takes 0.6
(``python bench/bench_core.py``, its "SVC decision" line; 2-core AMD EPYC).
:class:`SVCDecision` does that arithmetic from the same arrays (the ones
``classifier.load_model`` checks), with what depends only on the model computed once:
libsvm's one-vs-one values, then scikit-learn's one-vs-rest votes and confidences, equal
to ``decision_function``'s to rounding (``test/test_core_classifier.py`` compares them).
"""
from __future__ import annotations

import numpy as np

KERNELS = ("linear", "poly", "rbf", "sigmoid")


class SVCDecision:
    """``decision_function`` of ``svc``, an SVC fitted with decision_function_shape "ovr"
    on three or more classes with one of KERNELS."""

    def __init__(self, svc):
        if svc.kernel not in KERNELS or len(svc._n_support) < 3:
            raise ValueError(f"an SVC with kernel {svc.kernel!r} and {len(svc._n_support)} classes: "
                             f"SVCDecision takes one of {KERNELS} on three or more classes")
        self.kernel, self.gamma = svc.kernel, float(svc._gamma)
        self.coef0, self.degree = float(svc.coef0), svc.degree
        self.vectors = np.ascontiguousarray(svc.support_vectors_, np.float64)
        self.squared_norms = np.einsum("ij,ij->i", self.vectors, self.vectors)
        counts = np.asarray(svc._n_support, np.int64)
        n_classes, owner = len(counts), np.repeat(np.arange(len(counts)), counts)
        # libsvm's layout: a class-i vector's coefficient against class j is in row j - 1 of
        # the dual coefficients, a class-j vector's against class i in row i. Column
        # row * n_classes + c of ``by_class`` holds row's coefficients of the class-c
        # vectors, so one product gives every sum a pair needs.
        self.by_class = np.zeros((len(owner), (n_classes - 1) * n_classes))
        for row in range(n_classes - 1):
            self.by_class[np.arange(len(owner)), row * n_classes + owner] = svc._dual_coef_[row]
        first, second = np.triu_indices(n_classes, 1)  # each pair (i < j), in libsvm's order
        self.columns = ((second - 1) * n_classes + first, first * n_classes + second)
        self.intercepts = np.asarray(svc._intercept_, np.float64)
        self.to_first, self.to_second = np.eye(n_classes)[first], np.eye(n_classes)[second]

    def kernel_matrix(self, x: np.ndarray) -> np.ndarray:
        """(n, n_sv): the kernel between the rows of ``x`` and the support vectors."""
        dot = x @ self.vectors.T
        if self.kernel == "rbf":
            squared = np.einsum("ij,ij->i", x, x)[:, None] + self.squared_norms - 2.0 * dot
            return np.exp(-self.gamma * np.maximum(squared, 0.0))
        if self.kernel == "linear":
            return dot
        if self.kernel == "poly":
            return (self.gamma * dot + self.coef0) ** self.degree
        return np.tanh(self.gamma * dot + self.coef0)

    def one_vs_one(self, x: np.ndarray) -> np.ndarray:
        """(n, n_pairs): libsvm's decision value of each pair (i < j), positive for class i."""
        sums = self.kernel_matrix(x) @ self.by_class
        return sums[:, self.columns[0]] + sums[:, self.columns[1]] + self.intercepts

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """(n, n_classes): each class's one-vs-one votes (a tie goes to a pair's first class,
        as in libsvm) plus its summed confidences squashed into (-1/3, 1/3)."""
        pairs = self.one_vs_one(np.asarray(x, np.float64))
        votes = (pairs >= 0) @ self.to_first + (pairs < 0) @ self.to_second
        confidences = pairs @ (self.to_first - self.to_second)
        return votes + confidences / (3.0 * (np.abs(confidences) + 1.0))

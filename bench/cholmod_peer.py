#!/usr/bin/env python3
"""The flow benchmark's peer: factorises and solves the very matrix continua's
flow-server assembled (Matrix Market, lower triangle of an SPD matrix) with
CHOLMOD (scikit-sparse), or SciPy's SuperLU when scikit-sparse is missing.
Prints one JSON object: seconds for analyse, factor, refactor + solve (the
per-step cost with a reused analysis, best of --repeat), solve alone, the
relative residual, and the process's peak resident memory."""
import argparse
import json
import resource
import sys
import time

import numpy as np
import scipy.io
import scipy.sparse as sp


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("matrix")
    ap.add_argument("rhs")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    # mmread expands a `symmetric` file to the full matrix; rebuild it from the
    # lower triangle either way.
    lower = sp.tril(sp.csc_matrix(scipy.io.mmread(args.matrix))).tocsc()
    b = np.asarray(scipy.io.mmread(args.rhs)).ravel()
    a = (lower + sp.tril(lower, -1).T).tocsc()
    a.sort_indices()
    out = {"n": a.shape[0], "nnz_lower": int(lower.nnz)}
    try:
        from sksparse.cholmod import analyze

        out["peer"] = "cholmod"
        t = time.perf_counter()
        factor = analyze(a)
        out["analyse_seconds"] = time.perf_counter() - t
        t = time.perf_counter()
        factor.cholesky_inplace(a)
        out["factor_seconds"] = time.perf_counter() - t
        best_step, best_solve = float("inf"), float("inf")
        for _ in range(args.repeat):
            t = time.perf_counter()
            factor.cholesky_inplace(a)
            x = factor(b)
            best_step = min(best_step, time.perf_counter() - t)
            t = time.perf_counter()
            x = factor(b)
            best_solve = min(best_solve, time.perf_counter() - t)
        out["refactor_solve_seconds"] = best_step
        out["solve_seconds"] = best_solve
    except ImportError:
        from scipy.sparse.linalg import splu

        out["peer"] = "scipy-superlu"
        out["analyse_seconds"] = 0.0
        best_step, best_solve = float("inf"), float("inf")
        for _ in range(args.repeat):
            t = time.perf_counter()
            lu = splu(a)
            x = lu.solve(b)
            best_step = min(best_step, time.perf_counter() - t)
            t = time.perf_counter()
            x = lu.solve(b)
            best_solve = min(best_solve, time.perf_counter() - t)
        out["factor_seconds"] = best_step - best_solve
        out["refactor_solve_seconds"] = best_step
        out["solve_seconds"] = best_solve
    out["relative_residual"] = float(np.linalg.norm(a @ x - b) / np.linalg.norm(b))
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    json.dump(out, sys.stdout)
    print()


if __name__ == "__main__":
    main()

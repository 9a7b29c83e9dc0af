# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Domain exceptions of the ROS-free core (``quad_mpc_ros.core``).

Every exception derives from :class:`QuadMpcError`; those raised for bad arguments also derive
from :class:`ValueError`, so callers that catch ``ValueError`` keep working. Catch
:class:`QuadMpcError` to handle anything this library raises on purpose.
"""
from __future__ import annotations


class QuadMpcError(Exception):
    """Base class of every exception the core raises on purpose."""


class ValidationError(QuadMpcError, ValueError):
    """An argument has the wrong shape, type or value (non-finite, out of range)."""


class WeightsError(ValidationError):
    """A Q/R weight set cannot make an MPC: invalid values, no stabilising LQR law, or a
    singular QP Hessian."""


class ConfigError(ValidationError):
    """A configuration file or parameter set (weights YAML, scenario suites, estimator
    settings) is malformed or names something unknown."""


class CheckpointError(ValidationError):
    """A tuning checkpoint is unreadable or belongs to another configuration."""


class SolverError(QuadMpcError, RuntimeError):
    """A QP back-end could not be set up (the per-step failures are reported in the solution
    and answered by the fallback law, never raised)."""


class ExecutorError(QuadMpcError, RuntimeError):
    """An executor spec is invalid, a cluster cannot be reached, or a worker cannot run the
    project's tasks (e.g. the package is not installed there)."""

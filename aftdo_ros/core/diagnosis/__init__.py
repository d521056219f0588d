"""Fault diagnosis from the observer's inputs and estimate (docs/motor_loss.md).

``isolation``: per-motor thrust effectiveness (:class:`EffectivenessEstimator`),
the complete-loss isolator (:class:`LossIsolator`); ``loss_metrics``: the
motor-loss metrics of a run (:func:`motor_loss_metrics`).
"""

"""Measurement against ray-traced truth: truths (reference, refcache), named views and real
models (views, models), scoring candidates (compare, candidates, evaluate) and the tuner
(tune), with progress lines for the long ones (progress).

Depends on render, scene, images and errors.
"""

#!/usr/bin/env python3
"""The independent SSIM value that src/metrics/ssim.rs tests against.

Builds the two 48x40 images of `matches_scikit_image` (float32 arithmetic, as the Rust test)
and prints scikit-image's SSIM with Wang et al.'s settings (Gaussian 11x11, sigma 1.5,
population covariance, data range 1).  Run: python3 -m venv v && v/bin/pip install
scikit-image && v/bin/python docs/tools/ssim_reference.py
"""
import numpy as np
from skimage.metrics import structural_similarity

w, h = 48, 40
xs = np.arange(w, dtype=np.float32)[None, :]
ys = np.arange(h, dtype=np.float32)[:, None]
base = np.float32(0.5) + np.float32(0.4) * np.sin(xs * np.float32(0.31)) * np.cos(ys * np.float32(0.17))
x = np.clip(base, 0, 1).astype(np.float32)
xi = np.arange(w)[None, :]
yi = np.arange(h)[:, None]
noise = ((xi * 3 + yi * 5) % 7).astype(np.float32) / np.float32(7.0) - np.float32(0.5)
y = np.clip(np.float32(0.9) * base + np.float32(0.05) + np.float32(0.1) * noise, 0, 1).astype(np.float32)
v = structural_similarity(x.astype(np.float64), y.astype(np.float64), gaussian_weights=True,
                          sigma=1.5, use_sample_covariance=False, data_range=1.0)
print(repr(v))

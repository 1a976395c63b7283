# The demo study: builtin shapes only (nothing to download), 14 stimuli.
# Two models, each: the original, three watermarks (TSQ) of growing strength and amount of data, and three
# Gaussian noise levels along the normal. `meshstudy demo` builds and serves it.
id: demo
title: "Demo: how different do these meshes look?"
description: >-
  A small study on two procedural models (a chess king and a smooth blob), each shown unaltered and with
  graded watermarks and noise, so the whole platform can be tried without any file.

models:
  - id: king
    label: Chess king
    shape: chess_king
    variants:
      - {id: tsq-1, label: "watermark, light", distortion: tsq, params: {message: "demo", step: 0.002}, seed: 1}
      - {id: tsq-2, label: "watermark, medium", distortion: tsq, params: {message: "meshstudy demo", step: 0.005}, seed: 2}
      - {id: tsq-3, label: "watermark, strong", distortion: tsq, params: {message: "meshstudy demo", primitives: 200, step: 0.015}, seed: 3}
      - {id: noise-1, label: "noise, light", distortion: noise, params: {amplitude: 0.0005}, seed: 11}
      - {id: noise-2, label: "noise, medium", distortion: noise, params: {amplitude: 0.0015}, seed: 12}
      - {id: noise-3, label: "noise, strong", distortion: noise, params: {amplitude: 0.004}, seed: 13}
  - id: blob
    label: Blob
    shape: blob
    variants:
      - {id: tsq-1, label: "watermark, light", distortion: tsq, params: {message: "demo", step: 0.002}, seed: 1}
      - {id: tsq-2, label: "watermark, medium", distortion: tsq, params: {message: "meshstudy demo", step: 0.005}, seed: 2}
      - {id: tsq-3, label: "watermark, strong", distortion: tsq, params: {message: "meshstudy demo", primitives: 400, step: 0.015}, seed: 3}
      - {id: noise-1, label: "noise, light", distortion: noise, params: {amplitude: 0.0005}, seed: 11}
      - {id: noise-2, label: "noise, medium", distortion: noise, params: {amplitude: 0.0015}, seed: 12}
      - {id: noise-3, label: "noise, strong", distortion: noise, params: {amplitude: 0.004}, seed: 13}

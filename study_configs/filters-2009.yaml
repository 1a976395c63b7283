# The paper's demonstration II (Bian, Hu, Martin 2009, section 6, Table 5 and Figs. 8-10): the Laplacian filter
# (lambda 0.6) and the Gaussian (bilateral, Jones-Durand-Desbrun) filter (sigma_f 0.7, sigma_g 0.3, in mean edge
# lengths) applied 1, 3 and 10 times to the original horse, and to a noisy horse; every stimulus is compared
# with the original horse. 14 stimuli.
#
# "Gaussian noise of the order of magnitude 0.1" (units unstated in the paper) is read here as a standard
# deviation of 0.1 mean edge lengths along the normal. "Filtered 3 times" re-applies the filter to its own
# output (repeat: reapply); the other reading is `repeat: widen` of the bilateral filter.
#   meshstudy generate study_configs/filters-2009.yaml --models-dir ../shared/data/models
id: filters-2009
title: "Demonstration II of Bian, Hu and Martin (2009): Laplacian and Gaussian filters on a horse"
description: >-
  Rate how different each filtered model looks from the original: 0 = identical, 10 = very dissimilar.

models:
  - id: horse
    label: Horse
    file: horse_vhacd.off
    variants:
      - {id: laplacian-1, label: "Laplacian x1", distortion: laplacian, params: {lambda: 0.6, iterations: 1}}
      - {id: laplacian-3, label: "Laplacian x3", distortion: laplacian, params: {lambda: 0.6, iterations: 3}}
      - {id: laplacian-10, label: "Laplacian x10", distortion: laplacian, params: {lambda: 0.6, iterations: 10}}
      - {id: gaussian-1, label: "Gaussian x1", distortion: bilateral,
         params: {sigma_f: 0.7, sigma_g: 0.3, units: mean_edge, iterations: 1, repeat: reapply}}
      - {id: gaussian-3, label: "Gaussian x3", distortion: bilateral,
         params: {sigma_f: 0.7, sigma_g: 0.3, units: mean_edge, iterations: 3, repeat: reapply}}
      - {id: gaussian-10, label: "Gaussian x10", distortion: bilateral,
         params: {sigma_f: 0.7, sigma_g: 0.3, units: mean_edge, iterations: 10, repeat: reapply}}
      - {id: noisy, label: "noisy horse", distortion: noise, seed: 2009,
         params: {amplitude: 0.1, relative_to: mean_edge, distribution: gaussian, direction: normal}}
      - {id: noisy-laplacian-1, label: "noisy, Laplacian x1", after: noisy, distortion: laplacian,
         params: {lambda: 0.6, iterations: 1}}
      - {id: noisy-laplacian-3, label: "noisy, Laplacian x3", after: noisy, distortion: laplacian,
         params: {lambda: 0.6, iterations: 3}}
      - {id: noisy-laplacian-10, label: "noisy, Laplacian x10", after: noisy, distortion: laplacian,
         params: {lambda: 0.6, iterations: 10}}
      - {id: noisy-gaussian-1, label: "noisy, Gaussian x1", after: noisy, distortion: bilateral,
         params: {sigma_f: 0.7, sigma_g: 0.3, units: mean_edge, iterations: 1, repeat: reapply}}
      - {id: noisy-gaussian-3, label: "noisy, Gaussian x3", after: noisy, distortion: bilateral,
         params: {sigma_f: 0.7, sigma_g: 0.3, units: mean_edge, iterations: 3, repeat: reapply}}
      - {id: noisy-gaussian-10, label: "noisy, Gaussian x10", after: noisy, distortion: bilateral,
         params: {sigma_f: 0.7, sigma_g: 0.3, units: mean_edge, iterations: 10, repeat: reapply}}

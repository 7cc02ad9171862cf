"""The evaluation protocol of T2M (paper section 5.1.1; official-t2m-code.md section 11).

- ``t2mlab.eval.metrics``: the five metrics as pure numpy functions of evaluator embeddings
  (R-precision, MultiModal distance, FID, Diversity, MultiModality), their names, table order
  and better direction.
- ``t2mlab.eval.stats``: the summary over replications (mean +- 1.96 std / sqrt(R), population
  std, as the official code; a Student-t interval over training seeds) and Bayesian
  comparisons of ablation variants with emcee.
- ``t2mlab.eval.evaluator``: the contrastive text and motion encoders (the measuring
  instrument), trained once per dataset and cached, or loaded from the official ``finest.tar``.
- ``t2mlab.eval.protocol``: the replicated protocol (20 replications, regenerated test set,
  re-cropped ground truth, the real-motions row) with tidy records and provenance.

``metrics`` and ``stats`` import no torch, so they can be read and tested on their own;
``evaluator`` and ``protocol`` do. This package imports none of them eagerly.
"""

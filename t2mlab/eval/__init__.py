"""The evaluation protocol of T2M (paper section 5.1.1; official-t2m-code.md section 11).

- ``t2mlab.eval.metrics``: the five metrics as pure numpy functions of evaluator embeddings
  (R-precision, MultiModal distance, FID, Diversity, MultiModality).
- ``t2mlab.eval.stats``: the summary over replications (mean +- 1.96 std / sqrt(R), population
  std, as the official code) and Bayesian comparisons of ablation variants with emcee.

Nothing here imports torch, so the metrics can be read and tested on their own.
"""

"""cmr-report: the paper's tables and figures from cmr-sim2sim results files (merged).

Tables (markdown, mean +- std over episodes, best in bold: lowest, or highest for distance; every
table also gives falls as count / episodes and the success rate), from random-command runs:
  sim2sim.md        tracking error, DoF velocity, action rate, joint power per method (noise case I,
                    flat terrain when present), as the paper's sim-to-sim table
  noise_<case>.md   all seven metrics per method and terrain, one file per noise case
and from forward runs:
  forward.md        terrain level per policy x terrain and success per policy x difficulty, per case
  significance.md   per terrain, noise case and metric: CMR's difference to each baseline and whether
                    it exceeds two standard errors of the difference
Figures (PNG, matplotlib): success against difficulty (forward; 95 % Wilson intervals), forward
progress per terrain and method, a radar chart of the metrics under noise case III, a t-SNE
(scikit-learn) of latents along five trajectories of each latent policy under noise case I, and
the contraction probe's latent deviation against time when the results hold a probe.

Modules: `build` (the job), `tables`, `figures`, `stats`."""

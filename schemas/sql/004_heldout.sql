-- vtvl study store, version 4: what a task's point is worth off its training seeds, and whether its
-- optimizer converged (issue 17). Applied by vtvl/study/store.py inside one BEGIN IMMEDIATE transaction,
-- then PRAGMA user_version = 4.
--
-- `heldout_json`: the point flown on the study's validation seeds beside the baseline design (the base
-- files) - per objective the training and held-out statistics and the paired difference with its 95 %
-- interval and p-values, the failed and stable flights (vtvl.study.heldout.validate).
-- `convergence_json`: vtvl's convergence record of the task that found it - projected-gradient norm,
-- tolerance, gradients, last step, NLopt's result, verdict and reason (vtvl.study.convergence.assess).
-- Both NULL for the points of a store from before version 4: shown as "not validated" / "unknown".

ALTER TABLE pareto_points ADD COLUMN heldout_json TEXT;
ALTER TABLE pareto_points ADD COLUMN convergence_json TEXT;

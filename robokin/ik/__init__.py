"""Inverse kinematics: closed forms (:mod:`.analytic`), one-target numerical search (:mod:`.numeric`),
vectorised batches (:mod:`.batch`), the value objects they exchange (:mod:`.result`), and which of them (or
the compiled kernel, :mod:`.compiled`) serves a target (:mod:`.dispatch`) or a batch (:mod:`.dispatch_batch`)."""

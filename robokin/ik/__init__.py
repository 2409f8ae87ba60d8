"""Inverse kinematics: closed forms (:mod:`.analytic`), one-target numerical search (:mod:`.numeric`),
vectorised batches (:mod:`.batch`), and the value objects they exchange (:mod:`.result`)."""

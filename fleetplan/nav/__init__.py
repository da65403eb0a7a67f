"""Navigation filters: the on-board EKF (`onboard`), its measurement models (`ranging`), outlier
tests (`gating`), test courses (`course`); post-processing lives in `post`."""

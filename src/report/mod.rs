//! The self-contained HTML inspection report for maintenance planners.

//! One runner per figure and table of the reproduced papers, with plots and the report.

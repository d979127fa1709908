//! Studies of many RVEs: [`table`] (a sweep of states, probed and loaded along paths,
//! fitted and tabulated for continuum codes).

pub mod table;

//! Studies of many RVEs: [`table`] (a sweep of states, probed and loaded along paths,
//! fitted and tabulated for continuum codes) and [`compare`] (contact-law variants over
//! seeds, from one base scene).

pub mod accuracy;
pub mod compare;
pub mod plan;
pub mod table;

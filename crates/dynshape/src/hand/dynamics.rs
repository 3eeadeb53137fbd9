//! Joint-space dynamics of a finger: `M_H`, `h_H`, `g_H` of eq. (3).

"""The paper's printed numbers, transcribed: quotations to compare against, never inputs.

Every value here is copied from the paper as printed (misprints included; `opcount.report.content`
says where they are). Nothing in opcount computes from these numbers: the report sets them beside
what opcount counts, and the tests check the transcription against the paper's text.
"""

from __future__ import annotations

__all__ = ["TITLE", "AUTHORS", "CITATION", "TABLE1", "TABLE1_ETA", "TABLE1_CLAIM", "TABLE2", "TABLE3",
           "TABLE4", "TABLE4_ETA", "EQ3", "EQ3_TEXT", "SPEEDUP_CLAIM"]

#: The title as printed (in capitals there).
TITLE = "Multi-Agent System Inspired Distributed Control of a Serial-Link Robot"
#: The copy opcount reproduces prints no author names (its references list the group's earlier work).
AUTHORS: tuple[str, ...] = ()
CITATION = (f"“{TITLE}” (authors not printed in the copy reproduced here); "
            "Sections 3–7, Tables 1–4, Eqs. 3 and 6")

#: Table 1 (3R arm): joint -> (N_A, N_M, C_A, C_M, C_T); "total" the printed total row.
TABLE1 = {
    "1": (64, 104, 64, 416, 480),
    "2": (50, 78, 50, 312, 362),
    "3": (14, 22, 14, 88, 102),
    "total": (128, 204, 128, 816, 944),
}
#: Section 6: "We obtain a distribution effectiveness of 0.66 in this case".
TABLE1_ETA = 0.66
#: Section 6: "The maximal computational cost ... reduces from 944 units to 480 units".
TABLE1_CLAIM = (944, 480)
#: Section 6: "T_d^d = 0.5 T_c" (distributed delay against the centralized one).
SPEEDUP_CLAIM = 0.5

#: Table 2: N -> eta_d.
TABLE2 = {2: 0.64, 3: 0.66, 4: 0.69, 5: 0.72, 6: 0.75}

#: Table 3: (row, term as printed, in the paper's LaTeX, occurrences in joints 1, 2, 3).
TABLE3 = (
    (1, r"-l_1\ddot{\theta}_1^2 + s_1g", (9, 7, 2)),
    (2, r"l_1\ddot{\theta} + C_1g", (10, 7, 2)),
    (3, r"-l_2(\dot{\theta}_1 + \dot{\theta}_2)^2", (4, 3, 1)),
    (4, r"l_2(\ddot{\theta}_1 + \ddot{\theta}_2)", (5, 4, 1)),
    (5, r"l_2(\ddot{\theta}_1 + \ddot{\theta}_2 + \ddot{\theta}_3)", (2, 2, 1)),
    (6, r"-l_3(\dot{\theta}_1 + \dot{\theta}_2 + \dot{\theta}_3)^2", (1, 1, 0)),
)

#: Table 4 (3R arm, Table 3 terms computed once): joint -> (N_OA, N_OM, C_A, C_M, C_T).
TABLE4 = {
    "1": (30, 40, 30, 160, 190),
    "2": (24, 32, 24, 12, 152),
    "3": (6, 8, 6, 32, 38),
    "total": (60, 80, 60, 320, 30),
}
#: Section 6, after Table 4: "the distribution effectiveness eta_d = 0.66 even in this case".
TABLE4_ETA = 0.66

#: Eq. 3, N_Arith = 35.583 N^4 + 370.5 N^3 + 1676.9 N^2 + 3424 N + 2605: ascending powers.
EQ3 = (2605.0, 3424.0, 1676.9, 370.5, 35.583)
EQ3_TEXT = "N_Arith = 35.583N^4 + 370.5N^3 + 1676.9N^2 + 3424N + 2605"

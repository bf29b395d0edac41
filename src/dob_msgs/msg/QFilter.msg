# One joint's Q-filter Q(s) = num(s)/den(s) of a disturbance observer, with its design summary.
# Coefficients are highest power first: den = [a_n, ..., a_0], num = [b_m, ..., b_0] (eq. (16)).

string profile                  # profile name, e.g. "binomial" or "optimal"
string joint                    # joint name
float64[] numerator             # b_m ... b_0
float64[] denominator           # a_n ... a_0
uint8 order                     # whole order n
uint8 relative_order            # k = n - m
int8 internal_model_order       # q: a_l = b_l for l = 0..q (-1 if none)
float64 cutoff                  # cutoff frequency [rad/s] (binomial), NaN if not applicable
float64 gamma                   # achieved gamma of eq. (15), NaN if not applicable
string summary                  # one line of design information for people

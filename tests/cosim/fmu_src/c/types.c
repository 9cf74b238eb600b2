/* Test FMU "types": one parameter, input and output of every FMI type; outputs follow their
 * inputs (feedthrough), so a master's typed transfers can be checked value by value. */
#include "types_vars.h"

static int32_t steps; /* doSteps so far: y_count (one instance per process in the tests) */

void model_calc(Inst *in) {
    VAL(c_f64).f64 = 2.0 * F64(p_f64);
    VAL(l_f64).f64 = F64(u_f64) * F64(u_f64);
    VAL(y_f64).f64 = F64(u_f64) + F64(p_f64);                /* y = u + p */
    VAL(y_f32).f32 = VAL(u_f32).f32 * 2.0f + VAL(p_f32).f32; /* y = 2 u + p */
    VAL(y_int8).i8 = (int8_t)(VAL(u_int8).i8 + VAL(p_i8).i8);
    VAL(y_uint8).u8 = (uint8_t)(VAL(u_uint8).u8 + 1);
    VAL(y_int16).i16 = (int16_t)(VAL(u_int16).i16 - 1);
    VAL(y_uint16).u16 = (uint16_t)(VAL(u_uint16).u16 * 2);
    VAL(y_int32).i32 = VAL(u_int32).i32 * VAL(p_i32).i32;
    VAL(y_uint32).u32 = VAL(u_uint32).u32 + 3u;
    VAL(y_int64).i64 = VAL(u_int64).i64 - 5;
    VAL(y_uint64).u64 = VAL(u_uint64).u64 + VAL(p_u64).u64;
    VAL(y_bool).b = VAL(u_bool).b != VAL(p_bool).b;          /* xor */
    VAL(y_enum).i64 = VAL(u_enum).i64 == 3 ? 1 : VAL(u_enum).i64 + 1;
    VAL(y_strlen).i32 = in->s[SLOT_p_str] ? (int32_t)strlen(in->s[SLOT_p_str]) : 0;
    uint32_t sum = 0;
    for (size_t i = 0; i < in->binlen[SLOT_p_bin]; i++) sum += in->bin[SLOT_p_bin][i];
    VAL(y_binsum).u32 = sum;
    free(in->s[SLOT_y_str]);
    in->s[SLOT_y_str] = strdup(in->s[SLOT_p_str] ? in->s[SLOT_p_str] : "");
    VAL(y_count).i32 = steps;
}

size_t model_nx(const Inst *in) { (void)in; return 0; }
size_t model_nz(const Inst *in) { (void)in; return 0; }
void model_get_x(Inst *in, double *x) { (void)in; (void)x; }
void model_set_x(Inst *in, const double *x) { (void)in; (void)x; }
void model_dx(Inst *in, double *dx) { (void)in; (void)dx; }
void model_z(Inst *in, double *z) { (void)in; (void)z; }
void model_event(Inst *in, bool time_event) { (void)in; (void)time_event; }
double model_cs_step(void) { steps++; return 1e9; }

int model_check(Inst *in) {
    steps = 0;
    if (VAL(p_i32).i32 < 0 || VAL(p_i32).i32 > 5) {
        core_logf(in, 3, "p_i32 = %d is outside 0..5", VAL(p_i32).i32);
        return 1;
    }
    return 0;
}

/* Plans horizon problems with ecotraj's C interface (crates/eco-c, header eco.h).
 *
 * Usage: plan PLANNER PROBLEMS.txt
 *   PLANNER: qp or sqp.
 *   PROBLEMS.txt: one problem after another, each "problem" then "key value" lines (the keys
 *   are the EcoProblem fields; arrays as "leader_s N x1 .. xN"), ended by "end".
 * For each problem it resets the planner (so that each plan is a fresh one), plans, and prints
 * "plan STATUS ITERATIONS OBJECTIVE" and the lines "a ..." and "v ..." (%.17g).
 *
 * Build: cargo build -p eco-c, then
 *   cc -Icrates/eco-c/include examples/c/plan.c target/debug/libeco_c.a -lm -lpthread -ldl
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "eco.h"

#define MAX_STAGES 10000

static double leader_s[MAX_STAGES], leader_v[MAX_STAGES], grade[MAX_STAGES];

/* Reads "N x1 .. xN" into dst; returns N or -1. */
static long read_array(FILE *f, double *dst) {
    long n;
    if (fscanf(f, "%ld", &n) != 1 || n < 0 || n > MAX_STAGES) return -1;
    for (long i = 0; i < n; i++)
        if (fscanf(f, "%lf", &dst[i]) != 1) return -1;
    return n;
}

/* The scalar field of the problem named `key`, or NULL. */
static double *scalar_field(EcoProblem *p, const char *key) {
    struct { const char *name; double *field; } fields[] = {
        {"dt", &p->dt}, {"s0", &p->s0}, {"v0", &p->v0}, {"a_prev", &p->a_prev},
        {"w1", &p->w1}, {"w2", &p->w2}, {"w3", &p->w3},
        {"d_min", &p->d_min}, {"d_max", &p->d_max}, {"time_headway", &p->time_headway},
        {"a_min", &p->a_min}, {"a_max", &p->a_max},
        {"jerk_max", &p->jerk_max}, {"terminal_leader_decel", &p->terminal_leader_decel},
        {"terminal_energy_credit", &p->terminal_energy_credit},
        {"k1", &p->vehicle.k1}, {"k2", &p->vehicle.k2}, {"k3", &p->vehicle.k3},
        {"v_max", &p->vehicle.v_max}, {"u_max", &p->vehicle.u_max}, {"b_max", &p->vehicle.b_max},
        {"o0", &p->vehicle.fuel_o[0]}, {"o1", &p->vehicle.fuel_o[1]}, {"o2", &p->vehicle.fuel_o[2]},
        {"o3", &p->vehicle.fuel_o[3]}, {"o4", &p->vehicle.fuel_o[4]},
        {"c0", &p->vehicle.fuel_c[0]}, {"c1", &p->vehicle.fuel_c[1]}, {"c2", &p->vehicle.fuel_c[2]},
        {"idle_rate", &p->vehicle.idle_rate},
    };
    for (size_t i = 0; i < sizeof fields / sizeof fields[0]; i++)
        if (strcmp(key, fields[i].name) == 0) return fields[i].field;
    return NULL;
}

/* Reads the next problem into p (arrays into the static buffers): 1 read, 0 end of file, -1 bad. */
static int read_problem(FILE *f, EcoProblem *p) {
    char key[64];
    if (fscanf(f, "%63s", key) != 1) return 0;
    if (strcmp(key, "problem") != 0) return -1;
    eco_problem_default(p); /* every field not in the file keeps its default */
    long n_s = -1, n_v = -1, n_g = -1;
    while (fscanf(f, "%63s", key) == 1) {
        if (strcmp(key, "end") == 0) {
            if (n_s < 0 || n_s != n_v || n_s != n_g) return -1;
            p->stages = (size_t)n_s;
            p->leader_s = leader_s;
            p->leader_v = leader_v;
            p->grade = grade;
            return 1;
        }
        double *field = scalar_field(p, key);
        if (field != NULL) {
            if (fscanf(f, "%lf", field) != 1) return -1;
        } else if (strcmp(key, "leader_s") == 0) {
            n_s = read_array(f, leader_s);
        } else if (strcmp(key, "leader_v") == 0) {
            n_v = read_array(f, leader_v);
        } else if (strcmp(key, "grade") == 0) {
            n_g = read_array(f, grade);
        } else {
            fprintf(stderr, "plan: unknown key `%s`\n", key);
            return -1;
        }
    }
    return -1;
}

static void print_array(const char *name, const double *x, size_t n) {
    printf("%s", name);
    for (size_t i = 0; i < n; i++) printf(" %.17g", x[i]);
    printf("\n");
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s PLANNER PROBLEMS.txt\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[2], "r");
    if (f == NULL) {
        fprintf(stderr, "plan: cannot read %s\n", argv[2]);
        return 2;
    }
    EcoPlanner *planner = NULL;
    if (eco_planner_new(argv[1], NULL, &planner) != ECO_STATUS_OK) {
        fprintf(stderr, "plan: %s\n", eco_last_error());
        fclose(f);
        return 2;
    }
    EcoProblem problem;
    EcoPlan plan;
    int read, failed = 0;
    while ((read = read_problem(f, &problem)) == 1) {
        if (eco_planner_reset(planner) != ECO_STATUS_OK ||
            eco_planner_plan(planner, &problem, &plan) != ECO_STATUS_OK) {
            fprintf(stderr, "plan: %s\n", eco_last_error());
            failed = 1;
            break;
        }
        printf("plan %d %u %.17g\n", (int)plan.status, plan.iterations, plan.objective);
        print_array("a", plan.a, plan.stages);
        print_array("v", plan.v, plan.stages);
    }
    if (read < 0) {
        fprintf(stderr, "plan: malformed problem file %s\n", argv[2]);
        failed = 1;
    }
    eco_planner_free(planner);
    fclose(f);
    return failed ? 2 : 0;
}

/*
 * The exchange of `cpsgd bench` written with MPI, to measure OpenMPI on
 * the same machine on the same day: every round each rank writes every
 * byte of its payload, sends it to each graph neighbour and receives
 * each neighbour's (non-blocking sends and receives, then one wait), and
 * checks the first and last byte of what it got. Rounds are timed per rank like
 * an agent's round time; the CPU time of every rank over the measured
 * rounds, over their wall time, is `cores_busy`.
 *
 *   mpicc -O2 -o exchange exchange.c
 *   mpirun -np 6 ./exchange paper 64 20000
 *
 * `cpsgd bench --mpi` carries this file, builds it and runs every case.
 * Prints one JSON object: topology, payload_bytes, rounds,
 * rounds_per_second, round_time_p50_us, round_time_p99_us, cores_busy.
 */
#include <mpi.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

/* The paper's graph (Fig. 1), agents from 0. */
static const int PAPER[8][2] = {{0, 1}, {0, 3}, {0, 5}, {1, 2},
                                {1, 4}, {2, 3}, {3, 4}, {4, 5}};

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static double cpu_s(void) {
    struct rusage u;
    getrusage(RUSAGE_SELF, &u);
    return (double)u.ru_utime.tv_sec + (double)u.ru_utime.tv_usec * 1e-6 +
           (double)u.ru_stime.tv_sec + (double)u.ru_stime.tv_usec * 1e-6;
}

static unsigned char pattern(long t, int sender) {
    return (unsigned char)((unsigned char)t * 31u + (unsigned char)sender);
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    int rank, size;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    if (argc != 4) {
        if (rank == 0) fprintf(stderr, "usage: exchange paper|pingpong PAYLOAD_BYTES ROUNDS\n");
        MPI_Abort(MPI_COMM_WORLD, 2);
    }
    const char *topology = argv[1];
    long payload = atol(argv[2]), rounds = atol(argv[3]);
    int paper = strcmp(topology, "paper") == 0;
    if ((paper && size != 6) || (!paper && (strcmp(topology, "pingpong") || size != 2)) ||
        payload < 1 || rounds < 1) {
        if (rank == 0) fprintf(stderr, "paper needs 6 ranks, pingpong 2; payload and rounds >= 1\n");
        MPI_Abort(MPI_COMM_WORLD, 2);
    }
    int nb[8], deg = 0;
    if (paper) {
        for (int e = 0; e < 8; e++) {
            if (PAPER[e][0] == rank) nb[deg++] = PAPER[e][1];
            if (PAPER[e][1] == rank) nb[deg++] = PAPER[e][0];
        }
    } else {
        nb[deg++] = 1 - rank;
    }
    unsigned char *out = malloc(payload);
    unsigned char *in = malloc(payload * deg);
    double *times = malloc(sizeof(double) * rounds);
    MPI_Request req[16];
    long warm = rounds / 10 + 10;
    double t_start = 0, c_start = 0;
    for (long t = -warm; t < rounds; t++) {
        if (t == 0) {
            MPI_Barrier(MPI_COMM_WORLD);
            t_start = now_s();
            c_start = cpu_s();
        }
        double t0 = now_s();
        memset(out, pattern(t, rank), payload);
        for (int s = 0; s < deg; s++)
            MPI_Irecv(in + s * payload, (int)payload, MPI_BYTE, nb[s], 0, MPI_COMM_WORLD, &req[s]);
        for (int s = 0; s < deg; s++)
            MPI_Isend(out, (int)payload, MPI_BYTE, nb[s], 0, MPI_COMM_WORLD, &req[deg + s]);
        MPI_Waitall(2 * deg, req, MPI_STATUSES_IGNORE);
        for (int s = 0; s < deg; s++) {
            unsigned char want = pattern(t, nb[s]);
            if (in[s * payload] != want || in[s * payload + payload - 1] != want) {
                fprintf(stderr, "rank %d: round %ld from %d: wrong bytes\n", rank, t, nb[s]);
                MPI_Abort(MPI_COMM_WORLD, 1);
            }
        }
        if (t >= 0) times[t] = now_s() - t0;
    }
    double wall = now_s() - t_start, cpu = cpu_s() - c_start;
    double *all = rank == 0 ? malloc(sizeof(double) * rounds * size) : NULL;
    MPI_Gather(times, (int)rounds, MPI_DOUBLE, all, (int)rounds, MPI_DOUBLE, 0, MPI_COMM_WORLD);
    double cpu_sum = 0, wall_max = 0;
    MPI_Reduce(&cpu, &cpu_sum, 1, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
    MPI_Reduce(&wall, &wall_max, 1, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
    if (rank == 0) {
        long n = rounds * size;
        qsort(all, n, sizeof(double), cmp);
        printf("{\"topology\": \"%s\", \"payload_bytes\": %ld, \"rounds\": %ld, "
               "\"rounds_per_second\": %.1f, \"round_time_p50_us\": %.3f, "
               "\"round_time_p99_us\": %.3f, \"cores_busy\": %.2f}\n",
               topology, payload, rounds, rounds / wall_max, all[n / 2] * 1e6,
               all[(long)(n * 0.99)] * 1e6, cpu_sum / wall_max);
        free(all);
    }
    free(out);
    free(in);
    free(times);
    MPI_Finalize();
    return 0;
}

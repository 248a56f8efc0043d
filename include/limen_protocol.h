/*
 * limen bridge protocol, version 4: the datagrams between a haptic device driver, limen
 * and the robot. Specification: docs/protocol.md. Little-endian, fixed sizes, no padding.
 *
 * Use the structs with memcpy on a little-endian host (x86, ARM); on a big-endian host,
 * swap every field.
 *
 * Every datagram ends with a struct limen_trailer: the session (from a hello reply) and
 * a tag. With a key, tag = the first 16 bytes of HMAC-SHA256(key, every byte of the
 * datagram before the tag), for example with OpenSSL:
 *     unsigned char mac[32]; unsigned int len;
 *     HMAC(EVP_sha256(), key, 32, datagram, size - LIMEN_TAG_LEN, mac, &len);
 *     memcpy(datagram + size - LIMEN_TAG_LEN, mac, LIMEN_TAG_LEN);
 * and a received datagram is taken only if its tag is that (compare in constant time,
 * CRYPTO_memcmp). Without a key the tag is zero and unchecked.
 */
#ifndef LIMEN_PROTOCOL_H
#define LIMEN_PROTOCOL_H

#include <stdint.h>

#define LIMEN_MAGIC 0x4E4D494Cu /* "LIMN" */
#define LIMEN_VERSION 4u
#define LIMEN_TAG_LEN 16 /* bytes of HMAC-SHA256 kept */
#define LIMEN_KEY_LEN 32 /* bytes of a key (64 hexadecimal digits in a key file) */
#define LIMEN_JOINT_SLOTS 8 /* joint slots in replies and robot commands; joint_count are used */

enum limen_kind {
    LIMEN_DEVICE_STATE = 1,  /* driver -> limen */
    LIMEN_REPLY = 2,         /* limen -> driver */
    LIMEN_ROBOT_COMMAND = 3, /* limen -> robot */
    LIMEN_STATS_REQUEST = 4, /* anyone -> limen */
    LIMEN_STATS_REPLY = 5,   /* limen -> asker */
    LIMEN_HELLO = 6,         /* anyone -> limen: ask for the session */
    LIMEN_HELLO_REPLY = 7    /* limen -> asker */
};

#define LIMEN_REPLY_WATCHDOG 0x01u /* no valid device state for the watchdog period */
#define LIMEN_REPLY_RAMPING 0x02u  /* force ramping in (force_scale < 1) */
#define LIMEN_REPLY_SHUTDOWN 0x04u /* limen is stopping: last datagram, zero force */
#define LIMEN_ROBOT_HOLD 0x01u     /* hold the current position */
#define LIMEN_HELLO_DEVICE_SEEN 0x0001u /* hello reply header flag: device_seq is meaningful */

#pragma pack(push, 1)

struct limen_header {
    uint32_t magic;   /* LIMEN_MAGIC */
    uint8_t version;  /* LIMEN_VERSION */
    uint8_t kind;     /* enum limen_kind */
    uint16_t flags;   /* 0 (hello reply: LIMEN_HELLO_DEVICE_SEEN) */
    uint32_t seq;     /* +1 per datagram, wrapping; replies echo the state's */
};

struct limen_trailer {         /* 24 bytes, at the end of every datagram */
    uint64_t session;          /* limen's session (0 in a hello) */
    uint8_t tag[LIMEN_TAG_LEN]; /* HMAC-SHA256 of every byte before it, first 16 bytes; 0 without a key */
};

struct limen_device_state {    /* 68 bytes */
    struct limen_header header;
    uint64_t t_us;             /* driver's timestamp, echoed in the reply */
    double hip[3];             /* stylus, device frame (x right, y up, z towards the operator), m */
    struct limen_trailer trailer;
};

struct limen_hello {           /* 44 bytes */
    struct limen_header header;
    uint64_t nonce;            /* random; echoed in the reply */
    struct limen_trailer trailer;
};

struct limen_hello_reply {     /* 52 bytes */
    struct limen_header header;
    uint64_t nonce;            /* the hello's */
    uint32_t device_seq;       /* last accepted device state's seq (if LIMEN_HELLO_DEVICE_SEEN): start after it */
    uint32_t command_seq;      /* last robot command's seq */
    struct limen_trailer trailer; /* session: the one to use */
};

struct limen_stats_request {   /* 36 bytes */
    struct limen_header header;
    struct limen_trailer trailer;
};

struct limen_reply {           /* 184 bytes */
    struct limen_header header;
    uint64_t t_us;             /* echo of the device state's t_us */
    uint64_t server_time_us;   /* limen's clock */
    double force[3];           /* N, device frame: apply as is */
    double theta[4];           /* youBot: paper convention; other arms: the limited joints, rad */
    double q[LIMEN_JOINT_SLOTS]; /* joint command, controller convention, chain order, rad */
    uint16_t active;           /* bit per limit surface in contact (youBot: 0 A1min ... 8 workspace) */
    uint8_t state;             /* 0 free, 1 contact, 2 penetrating, 3 holding */
    uint8_t flags;             /* LIMEN_REPLY_* */
    float force_scale;         /* ramp, 0..1, already applied */
    uint8_t joint_count;       /* slots of q used (youBot 5, Panda 7); the rest are 0 */
    uint8_t reserved[3];
    struct limen_trailer trailer;
};

struct limen_robot_command {   /* 176 bytes */
    struct limen_header header;
    uint64_t server_time_us;
    double q[LIMEN_JOINT_SLOTS];  /* controller convention, chain order, rad (youBot: youbot_driver) */
    double qd[LIMEN_JOINT_SLOTS]; /* the command's velocity, the same joints, rad/s */
    uint8_t flags;             /* LIMEN_ROBOT_HOLD */
    uint8_t joint_count;       /* slots of q and qd used; the rest are 0 */
    uint8_t reserved[2];
    struct limen_trailer trailer;
};

struct limen_stats_reply {     /* 204 bytes */
    struct limen_header header;
    uint64_t packets, accepted, replies, robot_commands;
    uint64_t drop_short, drop_long, drop_bad_magic, drop_bad_version, drop_bad_kind;
    uint64_t drop_non_finite, drop_out_of_order, drop_duplicate, drop_other_sender;
    uint64_t late_ticks, watchdog_trips;
    uint64_t latency_median_ns, latency_p99_ns, latency_max_ns;
    uint64_t drop_bad_tag, drop_bad_session, hellos;
    struct limen_trailer trailer;
};

#pragma pack(pop)

#if defined(__STDC_VERSION__) && __STDC_VERSION__ >= 201112L
_Static_assert(sizeof(struct limen_header) == 12, "header is 12 bytes");
_Static_assert(sizeof(struct limen_trailer) == 24, "trailer is 24 bytes");
_Static_assert(sizeof(struct limen_device_state) == 68, "device state is 68 bytes");
_Static_assert(sizeof(struct limen_reply) == 184, "reply is 184 bytes");
_Static_assert(sizeof(struct limen_robot_command) == 176, "robot command is 176 bytes");
_Static_assert(sizeof(struct limen_stats_request) == 36, "stats request is 36 bytes");
_Static_assert(sizeof(struct limen_stats_reply) == 204, "stats reply is 204 bytes");
_Static_assert(sizeof(struct limen_hello) == 44, "hello is 44 bytes");
_Static_assert(sizeof(struct limen_hello_reply) == 52, "hello reply is 52 bytes");
#endif

#endif /* LIMEN_PROTOCOL_H */

/* The line on the floor and the TSL1401 linear CCD that looks at it.
 *
 * The track is a polyline. The CCD sits ccd_offset ahead of the front wheel, ccd_height above
 * the floor, tilted ccd_tilt below the horizontal; its 128-pixel row sees a segment of floor
 * across the heading, at distance ccd_height / tan(ccd_tilt) ahead, of width
 * 2 (ccd_height / sin(ccd_tilt)) tan(ccd_fov / 2). Each pixel reports the floor's brightness
 * darkened by the fraction of its footprint the line covers. Pixel 0 is the leftmost. */
#include <math.h>
#include "model.h"

enum { TRACK_NONE = 0, TRACK_STRAIGHT = 1, TRACK_CIRCLE = 2, TRACK_FIGURE8 = 3 };

void track_build(Model *m)
{
    const Variables *p = &m->v;
    const double a = p->track_size;
    int n = 0;
    switch (p->track) {
    case TRACK_STRAIGHT: /* the x axis */
        m->track_x[0] = -1e4; m->track_y[0] = 0;
        m->track_x[1] = 1e4;  m->track_y[1] = 0;
        n = 2;
        break;
    case TRACK_CIRCLE: /* radius a through the origin, heading +x there, counter-clockwise */
        n = 721;
        for (int k = 0; k < n; k++) {
            double t = 2 * M_PI * k / (n - 1);
            m->track_x[k] = a * sin(t);
            m->track_y[k] = a - a * cos(t);
        }
        break;
    case TRACK_FIGURE8: /* lemniscate of Gerono: lobes of length a each side, crossing at 90 deg */
        n = 1025;
        for (int k = 0; k < n; k++) {
            double t = 2 * M_PI * k / (n - 1);
            m->track_x[k] = a * sin(t);
            m->track_y[k] = a * sin(t) * cos(t);
        }
        break;
    default:
        n = 0;
    }
    m->n_track = n;
    m->n_chunks = 0;
    for (int first = 0; first + 1 < n; first += TRACK_CHUNK) {
        double *box = m->chunk_box[m->n_chunks++];
        const int last = first + TRACK_CHUNK < n - 1 ? first + TRACK_CHUNK : n - 1;
        box[0] = box[1] = m->track_x[first];
        box[2] = box[3] = m->track_y[first];
        for (int k = first + 1; k <= last; k++) {
            box[0] = fmin(box[0], m->track_x[k]); box[1] = fmax(box[1], m->track_x[k]);
            box[2] = fmin(box[2], m->track_y[k]); box[3] = fmax(box[3], m->track_y[k]);
        }
    }
}

/* Segments [first, last) of chunk c. */
static void chunk_segments(const Model *m, int c, int *first, int *last)
{
    *first = c * TRACK_CHUNK;
    *last = *first + TRACK_CHUNK < m->n_track - 1 ? *first + TRACK_CHUNK : m->n_track - 1;
}

/* max and min without fmax's NaN handling, which the compiler will not inline: the hot loops
 * below run on finite coordinates */
static inline double max2(double a, double b) { return a > b ? a : b; }
static inline double min2(double a, double b) { return a < b ? a : b; }

/* Distance from a point to a box, 0 inside it: no segment in the box is nearer. */
static double box_distance(const double box[4], double px, double py)
{
    const double dx = max2(max2(box[0] - px, 0.0), px - box[1]);
    const double dy = max2(max2(box[2] - py, 0.0), py - box[3]);
    return sqrt(dx * dx + dy * dy);
}

static double cross(double ax, double ay, double bx, double by) { return ax * by - ay * bx; }

/* Distance from the point to segment k of the track; *side_left says which side it is on. */
static double segment_distance(const Model *m, int k, double px, double py, int *side_left)
{
    const double ax = m->track_x[k], ay = m->track_y[k];
    const double dx = m->track_x[k + 1] - ax, dy = m->track_y[k + 1] - ay;
    const double len2 = dx * dx + dy * dy;
    double t = len2 > 0 ? ((px - ax) * dx + (py - ay) * dy) / len2 : 0.0;
    t = t < 0 ? 0 : (t > 1 ? 1 : t);
    const double ex = px - (ax + t * dx), ey = py - (ay + t * dy);
    *side_left = cross(dx, dy, px - ax, py - ay) >= 0;
    return sqrt(ex * ex + ey * ey);
}

/* Signed distance to the nearest segment (the first of equals), left of the track positive.
 * The segment nearest last time (track_hint) bounds the answer, so only chunks that may hold
 * one as near are searched; that changes the work, never the result. */
double track_signed_distance(Model *m, double px, double py)
{
    int side;
    const int hint = m->track_hint < m->n_track - 1 ? m->track_hint : 0;
    const double bound = segment_distance(m, hint, px, py, &side) * (1 + 1e-9) + 1e-12;
    double best = INFINITY, best_signed = 0.0;
    for (int c = 0; c < m->n_chunks; c++) {
        const double reach = box_distance(m->chunk_box[c], px, py);
        if (reach >= best || reach > bound) continue;
        int first, last;
        chunk_segments(m, c, &first, &last);
        for (int k = first; k < last; k++) {
            const double d = segment_distance(m, k, px, py, &side);
            if (d < best) {
                best = d;
                best_signed = side ? d : -d;
                m->track_hint = k;
            }
        }
    }
    return best_signed;
}

/* Darken the pixels that segment k of the track covers where it crosses the pixel row. */
static void cover_by_segment(const Model *m, int k, double cx, double cy, double lx, double ly,
                             double width, double cover[CCD_PIXELS])
{
    const double pw = width / CCD_PIXELS;
    const double ax = m->track_x[k], ay = m->track_y[k];
    const double dx = m->track_x[k + 1] - ax, dy = m->track_y[k + 1] - ay;
    const double denom = cross(dx, dy, lx, ly);
    if (fabs(denom) < 1e-12) return; /* segment parallel to the pixel row */
    const double t = cross(cx - ax, cy - ay, lx, ly) / denom;
    if (t < 0.0 || t >= 1.0) return;
    const double s = cross(cx - ax, cy - ay, dx, dy) / denom; /* along the row, left positive */
    /* the line's footprint on the row widens as it crosses the row at a slant */
    const double apparent = min2(m->v.line_width * sqrt(dx * dx + dy * dy) / fabs(denom), 4 * width);
    const double lo = s - 0.5 * apparent, hi = s + 0.5 * apparent;
    if (hi < -0.5 * width || lo > 0.5 * width) return;
    /* pixel j spans [w/2 - (j+1) pw, w/2 - j pw]: only those from j_lo to j_hi can overlap
     * [lo, hi] (one pixel of margin each side for rounding) */
    const int j_lo = (int)max2(0.0, floor((0.5 * width - hi) / pw) - 1);
    const int j_hi = (int)min2(CCD_PIXELS - 1, ceil((0.5 * width - lo) / pw) + 1);
    for (int j = j_lo; j <= j_hi; j++) {
        const double centre = 0.5 * width - (j + 0.5) * pw;
        const double overlap = min2(hi, centre + 0.5 * pw) - max2(lo, centre - 0.5 * pw);
        if (overlap > 0) cover[j] += overlap / pw;
    }
}

void ccd_render(Model *m, double pixels[CCD_PIXELS])
{
    const Variables *p = &m->v;
    const double hx = cos(p->psi), hy = sin(p->psi);   /* heading */
    const double lx = -hy, ly = hx;                     /* to the left */
    const double ahead = p->wheelbase + p->ccd_offset + p->ccd_height / tan(p->ccd_tilt);
    const double width = 2.0 * (p->ccd_height / sin(p->ccd_tilt)) * tan(0.5 * p->ccd_fov);
    const double cx = p->x + ahead * hx, cy = p->y + ahead * hy;
    double cover[CCD_PIXELS] = {0};

    /* a segment can darken the row only if it crosses the row's line within 2.5 widths of its
     * centre (half the row plus half the widest footprint, 4 widths): skip farther chunks */
    for (int c = 0; c < m->n_chunks; c++) {
        if (box_distance(m->chunk_box[c], cx, cy) > 2.5 * width) continue;
        int first, last;
        chunk_segments(m, c, &first, &last);
        /* a segment whose ends lie on one side of the row's line (beyond rounding) cannot
         * cross it: skip it without the exact test */
        double side_a = (m->track_x[first] - cx) * ly - (m->track_y[first] - cy) * lx;
        for (int k = first; k < last; k++) {
            const double side_b = (m->track_x[k + 1] - cx) * ly - (m->track_y[k + 1] - cy) * lx;
            const int apart = (side_a > 1e-9 && side_b > 1e-9) || (side_a < -1e-9 && side_b < -1e-9);
            side_a = side_b;
            if (!apart) cover_by_segment(m, k, cx, cy, lx, ly, width, cover);
        }
    }
    const int levels = p->ccd_levels;
    for (int j = 0; j < CCD_PIXELS; j++) {
        double c = cover[j] > 1.0 ? 1.0 : cover[j];
        double value = p->floor_brightness - (p->floor_brightness - p->line_brightness) * c;
        if (p->ccd_noise > 0) value += p->ccd_noise * model_gauss(m);
        value = value < 0 ? 0 : (value > 1 ? 1 : value);
        if (levels > 1) value = round(value * (levels - 1)) / (levels - 1);
        pixels[j] = value;
    }
}
